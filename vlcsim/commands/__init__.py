"""CLI subcommands: every module here defines ``register(subparsers)``; ``vlcsim.cli`` finds them."""
