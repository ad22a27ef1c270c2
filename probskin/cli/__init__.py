"""The ``probskin`` command line: each command parses its options, calls the library, writes files.

One module per group of commands (:mod:`~probskin.cli.modelfile`: info, init;
:mod:`~probskin.cli.fit`: estimate, sample; :mod:`~probskin.cli.comparisons`: compare, contrast;
:mod:`~probskin.cli.study`: simulate, batch, fetch-example, report; :mod:`~probskin.cli.demo`), what
they share in :mod:`~probskin.cli.common`, the options in :mod:`~probskin.cli.parser`, and
:func:`~probskin.cli.main.main`, the entry point that turns a user's error into exit code 2 and a
bug into exit code 1. Heavy libraries load inside the command that needs them.
"""

from probskin.cli.main import main

__all__ = ["main"]
