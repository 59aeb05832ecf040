"""``python -m hqp``: the ``hqp`` command."""

from .entry import main

main()
