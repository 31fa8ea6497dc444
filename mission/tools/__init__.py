"""Tools: the command line and the commands that are not a flight (evaluation, labelled frames, new missions)."""
