"""The thesis' chapter 5 study: scenarios as data, metrics, batch runs, tables and figures."""
