"""The benchmarks and the comparison, one module each; each is run by its command in scripts/ (the table in
docs/development.md), which calls its main(). Importing the package imports nothing."""
