"""Parameters: one declarative table (`table`), PX4 wire encoding (`encoding`), validated and
persisted values (`store`), and the generated documentation (`doc`)."""
