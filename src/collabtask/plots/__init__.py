"""``collabtask plot``: figures, one module per figure family (``collabtask plot --help``).

An adapter beside the command line: it reads the core packages' public
names and writes files; the core packages write none.
"""
