# The cpfloc command-line tool. Owned by the lead until subcommands exist.
