"""Markdown tables as the benchmarks print them: a header row, its separator, a row per record."""


def row(cells) -> str:
    """One table row, ``| a | b |``; a cell None is left blank, ``| |``."""
    return "|" + "".join(" |" if c is None else f" {c} |" for c in cells)


def table(header, rows) -> str:
    """The table's lines joined by newlines: the header, the separator, then each row's cells."""
    return "\n".join([row(header), "|" + "---|" * len(header)] + [row(r) for r in rows])
