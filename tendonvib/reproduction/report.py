"""Write the reproduction report as Markdown and HTML from one list of blocks."""

from __future__ import annotations

import html
from pathlib import Path

from tendonvib.files import write_text

__all__ = ["Report"]


class Report:
    """Blocks: headings, paragraphs, tables and images, rendered to both formats.

    Parameters
    ----------
    title : str
        The report's title (its ``h1``).
    """

    def __init__(self, title: str):
        self.title = title
        self.blocks: list[tuple] = []
        #: The words each claim and cause was stated in, every wording once: "claims" and "causes",
        #: each by id (see :mod:`.sections`).
        self.phrases: dict[str, dict[str, list[str]]] = {"claims": {}, "causes": {}}

    def said(self, kind: str, cid: str, text: str) -> str:
        """Keep the words a claim or a cause was stated in (every wording once).

        Parameters
        ----------
        kind : str
            ``"claims"`` or ``"causes"``.
        cid : str
            The claim's or cause's id.
        text : str
            The words.

        Returns
        -------
        str
            ``text``.
        """
        words = self.phrases[kind].setdefault(cid, [])
        if text not in words:
            words.append(text)
        return text

    def h2(self, text: str) -> None:
        """Add a section heading.

        Parameters
        ----------
        text : str
            The heading.
        """
        self.blocks.append(("h2", text))

    def p(self, text: str) -> None:
        """Add a paragraph.

        Parameters
        ----------
        text : str
            The paragraph.
        """
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list]) -> None:
        """Add a table; floats are written with 4 significant digits.

        Parameters
        ----------
        header : list of str
            The column names.
        rows : list of list
            The cells, row by row.
        """
        self.blocks.append(("table", header, [[_fmt(c) for c in r] for r in rows]))

    def img(self, path: Path, caption: str) -> None:
        """Add a figure, by its file name beside the report.

        Parameters
        ----------
        path : path-like
            The image (only its name is kept: the report and its figures share a folder).
        caption : str
            The caption.
        """
        self.blocks.append(("img", Path(path).name, caption))

    def markdown(self) -> str:
        """The report as Markdown."""
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b[0] == "h2":
                out += [f"## {b[1]}", ""]
            elif b[0] == "p":
                out += [b[1], ""]
            elif b[0] == "table":
                out += ["| " + " | ".join(b[1]) + " |", "|" + "---|" * len(b[1])]
                out += ["| " + " | ".join(r) + " |" for r in b[2]]
                out.append("")
            elif b[0] == "img":
                out += [f"![{b[2]}]({b[1]})", "", f"*{b[2]}*", ""]
        return "\n".join(out)

    def html(self) -> str:
        """The report as a standalone HTML page."""
        e = html.escape
        out = [
            f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(self.title)}</title>",
            "<style>body{font-family:sans-serif;max-width:900px;margin:2em auto;line-height:1.4}"
            "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
            "text-align:right}img{max-width:100%}figcaption{font-style:italic;font-size:90%}</style>"
            "</head><body>",
            f"<h1>{e(self.title)}</h1>",
        ]
        for b in self.blocks:
            if b[0] == "h2":
                out.append(f"<h2>{e(b[1])}</h2>")
            elif b[0] == "p":
                out.append(f"<p>{e(b[1])}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in b[1]) + "</tr>")
                out += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in b[2]]
                out.append("</table>")
            elif b[0] == "img":
                out.append(f"<figure><img src='{e(b[1])}' alt='{e(b[2])}'><figcaption>{e(b[2])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out)

    def write(self, folder: Path, force: bool = False) -> tuple[Path, Path]:
        """Write ``report.md`` and ``report.html`` atomically into ``folder``.

        Parameters
        ----------
        folder : path-like
            The folder to write into.
        force : bool
            Replace existing reports.

        Returns
        -------
        (pathlib.Path, pathlib.Path)
            The Markdown and the HTML file.

        Raises
        ------
        OutputError
            A report exists and ``force`` is false, or it cannot be written.
        """
        md = write_text(self.markdown(), Path(folder) / "report.md", force)
        return md, write_text(self.html(), Path(folder) / "report.html", force)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
