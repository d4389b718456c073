"""``python -m pegexp``: the command line, as the ``pegexp`` script runs it."""

from pegexp.cli import main

main(prog_name="pegexp")
