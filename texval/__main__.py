from texval.cli import entry

entry()
