"""Parameters: one declarative table (`table`), validated and persisted values (`store`), and the
generated documentation (`doc`). The wire encoding is PX4's (`px4.wire`)."""
