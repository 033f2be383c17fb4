"""Session and posture CSV files (docs/host-simulator.md).

Layout: any number of `#` comment lines (and blank lines) before one header row, then one
numeric row per sample. Columns are found by name; columns nobody asked for are kept but never
required. Everything is read as float64 (ADC sums are integers far below 2**53, so they stay
exact); `read_posture` turns `flags` into int64.

`read_session` returns a `Session`: a plain dict of column name -> 1-D array whose `comments`
attribute lists the comment lines, without the leading `#` and one following space.
"""
import numpy as np

SESSION_COLUMNS = (
    ['t', 'gyro_x', 'gyro_y', 'gyro_z']
    + ['acc_a_x', 'acc_a_y', 'acc_a_z', 'acc_b_x', 'acc_b_y', 'acc_b_z']
    + ['wrist_x', 'wrist_y', 'wrist_z']
    + ['hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']
)
TRUTH_COLUMNS = (
    [f'true_theta{i}' for i in range(1, 8)]
    + [f'true_qs{i}' for i in range(4)]
    + ['true_bias_x', 'true_bias_y', 'true_bias_z']
)
POSTURE_COLUMNS = (
    ['t']
    + [f'qs{i}' for i in range(4)] + [f'qe{i}' for i in range(4)] + [f'qw{i}' for i in range(4)]
    + [f'theta{i}' for i in range(1, 8)]
    + ['bias_x', 'bias_y', 'bias_z', 'flags']
)

FLOAT_FORMAT = '%.9g'


class Session(dict):
    """Column name -> array, plus the file's comment lines in `comments`."""

    def __init__(self, columns=(), comments=(), first_data_line=None):
        super().__init__(columns)
        self.comments = list(comments)
        self.first_data_line = first_data_line   # 1-based file line of data row 0


def _parse_error(path, lines, first_data, header, table_error):
    """Find the offending cell; only runs after the fast parser failed, so speed is moot."""
    for offset, line in enumerate(lines[first_data:]):
        line_number = first_data + offset + 1
        if not line.strip():
            continue
        if line.strip().startswith('#'):
            return ValueError(f'{path}:{line_number}: comment after the header '
                              '(comments must come before it)')
        fields = line.split(',')
        if len(fields) != len(header):
            return ValueError(f'{path}:{line_number}: {len(fields)} fields, '
                              f'the header has {len(header)} columns')
        for column_number, (name, field) in enumerate(zip(header, fields), start=1):
            try:
                float(field)
            except ValueError:
                return ValueError(f'{path}:{line_number}: column {column_number} {name!r}: '
                                  f'cannot read {field.strip()!r} as a number')
    return ValueError(f'{path}: unreadable data ({table_error})')


def _read_table(path, required):
    with open(path, 'r', encoding='utf-8') as handle:
        lines = handle.read().splitlines()
    comments = []
    header_index = None
    for index, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith('#'):
            text = stripped[1:]
            comments.append(text[1:] if text.startswith(' ') else text)
            continue
        header_index = index
        break
    if header_index is None:
        raise ValueError(f'{path}: no header row')
    header = [name.strip() for name in lines[header_index].split(',')]
    header_line = header_index + 1
    for column_number, name in enumerate(header, start=1):
        if not name:
            raise ValueError(f'{path}:{header_line}: column {column_number} has an empty name')
    duplicates = sorted({name for name in header if header.count(name) > 1})
    if duplicates:
        raise ValueError(f'{path}:{header_line}: duplicate column(s) {", ".join(duplicates)}')
    missing = [name for name in required if name not in header]
    if missing:
        raise ValueError(f'{path}:{header_line}: header lacks required column(s) '
                         f'{", ".join(missing)}')

    first_data = header_index + 1
    data_lines = lines[first_data:]
    while data_lines and not data_lines[-1].strip():
        data_lines.pop()
    # np.loadtxt would skip an inner blank line and shift every later row number.
    blank = [i for i, line in enumerate(data_lines) if not line.strip()]
    if blank:
        raise ValueError(f'{path}:{first_data + blank[0] + 1}: blank line inside the data')
    if not data_lines:
        table = np.empty((0, len(header)))
    else:
        try:
            # comments=None: a '#' after the header is an error, not something to skip.
            table = np.loadtxt(data_lines, delimiter=',', comments=None, ndmin=2, dtype=float)
        except ValueError as error:
            raise _parse_error(path, lines, first_data, header, error) from None
        if table.shape[1] != len(header):
            raise _parse_error(path, lines, first_data, header, 'field count')
    return Session({name: table[:, i].copy() for i, name in enumerate(header)}, comments,
                   first_data + 1)


def read_session(path, required=SESSION_COLUMNS):
    """Read a session CSV; `required` lists the columns that must be present.

    Raises ValueError naming the file, line and column for missing columns, wrong field counts
    and non-numeric fields.
    """
    return _read_table(path, required)


def read_posture(path, required=POSTURE_COLUMNS):
    """Read a posture CSV (same layout rules as a session); `flags` comes back as int64."""
    posture = _read_table(path, required)
    if 'flags' in posture:
        flags = posture['flags']
        not_integer = ~np.isfinite(flags) | (flags != np.round(flags))
        if np.any(not_integer):
            row = int(np.argmax(not_integer))
            raise ValueError(f'{path}:{posture.first_data_line + row}: column \'flags\': '
                             f'{flags[row]!r} is not an integer')
        posture['flags'] = flags.astype(np.int64)
    return posture


def write_session(path, columns, comments=()):
    """Write columns (name -> 1-D array, in dict order) as CSV after `# ` comment lines.

    Integer arrays (numpy integer or bool dtype) are written as integers, the rest with
    FLOAT_FORMAT. A comment may be given with or without its leading '#'.
    """
    names = list(columns)
    if not names:
        raise ValueError('no columns to write')
    arrays = [np.asarray(columns[name]) for name in names]
    lengths = {array.shape for array in arrays}
    if len(lengths) != 1 or len(next(iter(lengths))) != 1:
        raise ValueError('columns must be 1-D arrays of one common length, got shapes '
                         + ', '.join(f'{n}={a.shape}' for n, a in zip(names, arrays)))
    for name in names:
        if ',' in name or not name.strip() or name.strip().startswith('#'):
            raise ValueError(f'bad column name {name!r}')
    is_integer = [np.issubdtype(a.dtype, np.integer) or a.dtype == bool for a in arrays]
    row_format = ','.join('%d' if integer else FLOAT_FORMAT for integer in is_integer)
    # One object table and one %-format per row: about ten times faster than np.savetxt's
    # per-column formatting, and the integers keep their exact value.
    rows = list(zip(*[a.astype(np.int64).tolist() if integer else a.astype(float).tolist()
                      for a, integer in zip(arrays, is_integer)]))
    with open(path, 'w', encoding='utf-8', newline='\n') as handle:
        for comment in comments:
            text = str(comment)
            if text.startswith('#'):
                text = text[1:].lstrip(' ')
            if '\n' in text:
                raise ValueError(f'comment spans lines: {text!r}')
            handle.write(f'# {text}'.rstrip() + '\n')
        handle.write(','.join(names) + '\n')
        if rows:
            handle.write('\n'.join(row_format % row for row in rows))
            handle.write('\n')


def write_posture(path, columns, comments=()):
    """Write a posture file: the POSTURE_COLUMNS first in contract order, flags as integers."""
    missing = [name for name in POSTURE_COLUMNS if name not in columns]
    if missing:
        raise ValueError(f'posture lacks column(s) {", ".join(missing)}')
    ordered = {name: columns[name] for name in POSTURE_COLUMNS}
    ordered['flags'] = np.asarray(columns['flags']).astype(np.int64)
    ordered.update({name: value for name, value in columns.items() if name not in ordered})
    write_session(path, ordered, comments)


def comment_fields(comments, key):
    """Parse the `key: a=1 b=2` comment line into {'a': '1', 'b': '2'} (None if absent)."""
    prefix = key + ':'
    for comment in comments:
        if comment.startswith(prefix):
            fields = {}
            for item in comment[len(prefix):].split():
                name, _, value = item.partition('=')
                fields[name] = value
            return fields
    return None
