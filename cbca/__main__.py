"""python -m cbca: the command line."""

from cbca.cli import main

main()
