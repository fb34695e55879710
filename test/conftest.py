"""Test-session settings shared by every test module.

`make test` runs the suite in two pytest-xdist workers (`--dist load`), which take the tests in
collection order. So the longest go first: started last, `bench paper --quick` (about 2.5 of
the suite's 10.5 serial minutes) would run alone at the end while the other worker idles.
(`--dist loadfile` would not help: it sends the files with the most tests first.)
"""
LONGEST_FIRST = ('test_bench_paper.py', 'test_demo.py')


def pytest_collection_modifyitems(items):
    """Move the longest test files to the front; keep every other order as collected."""
    def rank(item):
        name = item.path.name
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)
    items.sort(key=rank)  # sort is stable: the order within a rank is the collected one
