"""The repository stands on its own: every document a file cites is in it, and nothing cites
notes that a clone does not have or the issues work was tracked in."""
import pathlib
import re
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEXT_SUFFIXES = {'.c', '.h', '.py', '.md', '.mk', '.sh', '.txt', '.dbc', '.ld', '.cfg', ''}
# "docs/method.md", "method.md", "firmware/fixed/README.md", "README.md in this folder".
CITED_DOCUMENT = re.compile(r'(?<![\w/.-])((?:[\w-]+/)*[\w-]+\.md)\b')
ABSENT_NOTES = re.compile(r'DESIGN\.md|beside this repository|design notes')
ISSUE_REFERENCE = re.compile(r'\bissues? #?\d+|\(issue\b|the issue\b', re.IGNORECASE)


def tracked_text_files():
    names = subprocess.run(['git', 'ls-files'], cwd=ROOT, check=True, capture_output=True,
                           text=True).stdout.split('\n')
    for name in names:
        path = ROOT / name
        if not name or name.startswith('tests/fuzz/corpus/') or not path.is_file():
            continue
        if path.suffix in TEXT_SUFFIXES or name in ('Makefile', '.ci/run'):
            try:
                yield name, path.read_text(encoding='utf-8')
            except UnicodeDecodeError:
                continue


def resolves(citing, document):
    here = (ROOT / citing).parent
    return any((base / document).is_file() for base in (ROOT, here, ROOT / 'docs'))


def test_every_cited_document_is_in_the_repository():
    missing = []
    for name, text in tracked_text_files():
        for match in CITED_DOCUMENT.finditer(text):
            if not resolves(name, match.group(1)):
                line = text.count('\n', 0, match.start()) + 1
                missing.append(f'{name}:{line}: {match.group(1)}')
    assert not missing, '\n'.join(missing)


def test_nothing_cites_notes_outside_the_repository_or_an_issue():
    found = []
    for name, text in tracked_text_files():
        if name == 'tests/python/test_docs.py':
            continue
        for pattern in (ABSENT_NOTES, ISSUE_REFERENCE):
            for match in pattern.finditer(text):
                line = text.count('\n', 0, match.start()) + 1
                found.append(f'{name}:{line}: {match.group(0)}')
    assert not found, '\n'.join(found)
