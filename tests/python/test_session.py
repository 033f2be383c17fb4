"""Session and posture CSV reading and writing (docs/host-simulator.md)."""
import time

import numpy as np
import pytest

from armpose import session


def write_text(tmp_path, text, name='s.csv'):
    path = tmp_path / name
    path.write_text(text)
    return path


def minimal_header():
    return ','.join(session.SESSION_COLUMNS)


def minimal_row(value=0.5):
    return ','.join([repr(value)] * len(session.SESSION_COLUMNS))


def test_round_trip_keeps_values_types_order_and_comments(tmp_path):
    rng = np.random.default_rng(0)
    columns = {'t': np.arange(5) / 1000.0}
    columns.update({name: rng.normal(size=5) * 10.0 ** rng.integers(-8, 4)
                    for name in session.SESSION_COLUMNS[1:]})
    columns['adc_gyro_x'] = np.array([0, 1, 16380, 8272, 7], dtype=np.int64)
    columns['tiny'] = np.array([1e-300, -2.5e-12, 0.0, 123456789.0, np.nan])
    path = tmp_path / 'r.csv'
    session.write_session(path, columns, ['adc: bits=12 oversample=4', '# already marked', ''])
    text = path.read_text()
    assert text.startswith('# adc: bits=12 oversample=4\n# already marked\n#\n')
    assert '\n0,' in text or ',0,' in text                  # integers written as integers
    read = session.read_session(path)
    assert list(read) == list(columns)
    assert read.comments == ['adc: bits=12 oversample=4', 'already marked', '']
    for name, values in columns.items():
        # '%.9g' keeps 9 significant digits: relative error below 5e-9.
        np.testing.assert_allclose(read[name], values, rtol=5e-9, atol=0, err_msg=name)
    np.testing.assert_array_equal(read['adc_gyro_x'], [0, 1, 16380, 8272, 7])
    assert session.comment_fields(read.comments, 'adc') == {'bits': '12', 'oversample': '4'}
    assert session.comment_fields(read.comments, 'geometry') is None


def test_comments_and_blank_lines_anywhere_before_the_header(tmp_path):
    names = ['extra'] + list(reversed(session.SESSION_COLUMNS))
    text = ('\n# first\n\n#second\n   # third\n' + ','.join(names) + '\n'
            + ','.join(str(float(i)) for i in range(len(names))) + '\n'
            + ','.join(str(float(-i)) for i in range(len(names))) + '\n\n\n')
    read = session.read_session(write_text(tmp_path, text))
    assert read.comments == ['first', 'second', 'third']
    # Columns are found by name, whatever the order; extra columns come along unasked.
    assert read['extra'].tolist() == [0.0, 0.0]
    assert read['t'].tolist() == [len(names) - 1.0, -(len(names) - 1.0)]
    assert read.first_data_line == 7


def test_missing_column_names_the_header_line_and_column(tmp_path):
    names = [n for n in session.SESSION_COLUMNS if n != 'acc_b_y']
    path = write_text(tmp_path, '# c\n' + ','.join(names) + '\n' + ','.join(['1'] * len(names)))
    with pytest.raises(ValueError, match=r's\.csv:2: .*acc_b_y') as error:
        session.read_session(path)
    assert 'acc_b_x' not in str(error.value)


def test_non_numeric_field_names_line_and_column(tmp_path):
    row = minimal_row().split(',')
    row[2] = 'abc'                                      # gyro_y, third column
    text = '# c\n# c\n' + minimal_header() + '\n' + minimal_row() + '\n' + ','.join(row) + '\n'
    with pytest.raises(ValueError, match=r"s\.csv:5: column 3 'gyro_y': .*'abc'"):
        session.read_session(write_text(tmp_path, text))


def test_empty_field_and_short_row_name_their_line(tmp_path):
    row = minimal_row().split(',')
    row[-1] = ''
    text = minimal_header() + '\n' + ','.join(row) + '\n'
    with pytest.raises(ValueError, match=r":2: column 17 'hand_q3'"):
        session.read_session(write_text(tmp_path, text))
    text = minimal_header() + '\n' + minimal_row() + '\n' + minimal_row() + ',7\n'
    with pytest.raises(ValueError, match=r':3: 18 fields, the header has 17'):
        session.read_session(write_text(tmp_path, text, 'b.csv'))


def test_other_malformed_files(tmp_path):
    with pytest.raises(ValueError, match='no header'):
        session.read_session(write_text(tmp_path, '# only\n\n', 'a.csv'))
    text = minimal_header() + ',t\n'
    with pytest.raises(ValueError, match=r':1: duplicate column\(s\) t'):
        session.read_session(write_text(tmp_path, text, 'b.csv'))
    text = minimal_header() + '\n' + minimal_row() + '\n\n' + minimal_row() + '\n'
    with pytest.raises(ValueError, match=r':3: blank line inside'):
        session.read_session(write_text(tmp_path, text, 'c.csv'))
    text = minimal_header() + '\n# late comment\n' + minimal_row() + '\n'
    with pytest.raises(ValueError, match=r':2: comment after the header'):
        session.read_session(write_text(tmp_path, text, 'd.csv'))
    # A header with no data rows is a valid, empty session.
    empty = session.read_session(write_text(tmp_path, minimal_header() + '\n', 'e.csv'))
    assert empty['t'].shape == (0,)


def test_posture_reading_and_flags(tmp_path):
    n = 4
    columns = {name: np.linspace(0, 1, n) for name in session.POSTURE_COLUMNS}
    columns['flags'] = np.array([0, 1, 6, 2 ** 31], dtype=np.int64)
    columns['extra'] = np.ones(n)
    path = tmp_path / 'p.csv'
    session.write_posture(path, columns)
    header = path.read_text().splitlines()[0].split(',')
    assert header == session.POSTURE_COLUMNS + ['extra']
    posture = session.read_posture(path)
    assert posture['flags'].dtype == np.int64
    assert posture['flags'].tolist() == [0, 1, 6, 2 ** 31]
    lines = path.read_text().splitlines()
    fields = lines[2].split(',')
    fields[header.index('flags')] = '1.5'
    lines[2] = ','.join(fields)
    bad = write_text(tmp_path, '\n'.join(lines) + '\n', 'bad.csv')
    with pytest.raises(ValueError, match=r"bad\.csv:3: column 'flags'"):
        session.read_posture(bad)
    with pytest.raises(ValueError, match='theta7'):
        session.write_posture(tmp_path / 'x.csv', {k: v for k, v in columns.items()
                                                   if k != 'theta7'})


def test_writer_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match='common length'):
        session.write_session(tmp_path / 'a.csv', {'t': np.zeros(3), 'x': np.zeros(4)})
    with pytest.raises(ValueError, match='column name'):
        session.write_session(tmp_path / 'a.csv', {'a,b': np.zeros(3)})
    with pytest.raises(ValueError, match='spans lines'):
        session.write_session(tmp_path / 'a.csv', {'t': np.zeros(3)}, ['one\ntwo'])


def test_twenty_seconds_of_sixty_columns_is_fast(tmp_path):
    rows = 20001
    rng = np.random.default_rng(1)
    columns = {f'c{i}': rng.normal(size=rows) for i in range(46)}
    columns.update({f'adc{i}': rng.integers(0, 16380, rows) for i in range(14)})
    path = tmp_path / 'big.csv'
    started = time.perf_counter()
    session.write_session(path, columns, ['x'])
    written = time.perf_counter() - started
    started = time.perf_counter()
    read = session.read_session(path, required=[])
    elapsed_read = time.perf_counter() - started
    assert written < 2.0 and elapsed_read < 2.0, (written, elapsed_read)
    np.testing.assert_array_equal(read['adc3'], columns['adc3'])
