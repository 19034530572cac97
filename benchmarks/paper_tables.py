"""Reproduce Tables 3 and 4 of Chettibi & Lemoine (2007) on the shipped SCARA.

Plans the 18 cases (Table 2's three tasks x mu in {0.2, 0.6, 1} x cubic/quintic splines, searching
the number of segments), solves the fine-mesh reference of each, and prints the paper's figures
next to emtraj's as a Markdown table. Same as ``emtraj reproduce``.

    python benchmarks/paper_tables.py [--no-reference] [--markdown table.md]
"""

import sys

from emtraj.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
