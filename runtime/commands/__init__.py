"""One module per `motorik` subcommand: add_arguments(parser), run(args) -> int."""
