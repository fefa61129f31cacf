"""A small HTML scanner for the report tests (stdlib html.parser only)."""

from __future__ import annotations

from html.parser import HTMLParser


class Scan(HTMLParser):
    """Collects sections, tags with their attributes, script bodies, tables and text."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.sections: dict[str, dict] = {}
        self.scripts: list[str] = []
        self.text: list[str] = []
        self.tables: list[dict] = []  # {"section", "caption_or_h3", "headers", "rows": [[(text, data-value)]]}
        self._section = None
        self._in_script = False
        self._script: list[str] = []
        self._h3 = None
        self._in_h3 = False
        self._table = None
        self._cell = None
        self._row = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag == "section":
            self._section = a.get("data-section")
            self.sections[self._section] = {"available": a.get("data-available"), "text": []}
        elif tag == "script":
            self._in_script, self._script = True, []
        elif tag == "h3":
            self._in_h3, self._h3 = True, ""
        elif tag == "table":
            self._table = {"section": self._section, "title": self._h3, "headers": [], "rows": []}
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._table is not None:
            self._cell = {"tag": tag, "text": "", "value": a.get("data-value")}

    def handle_endtag(self, tag):
        if tag == "script":
            self._in_script = False
            self.scripts.append("".join(self._script))
        elif tag == "h3":
            self._in_h3 = False
        elif tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell)
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._row and all(c["tag"] == "th" for c in self._row):
                self._table["headers"] = [c["text"] for c in self._row]
            else:
                self._table["rows"].append(self._row)
            self._row = None
        elif tag == "table" and self._table is not None:
            self.tables.append(self._table)
            self._table = None
        elif tag == "section":
            self._section = None

    def handle_data(self, data):
        if self._in_script:
            self._script.append(data)
            return
        self.text.append(data)
        if self._in_h3:
            self._h3 += data
        if self._cell is not None:
            self._cell["text"] += data
        if self._section is not None:
            self.sections[self._section]["text"].append(data)


def scan(html_text: str) -> Scan:
    s = Scan()
    s.feed(html_text)
    s.close()
    return s


def figures(doc: Scan) -> list[tuple[list, dict]]:
    """(data, layout) of every figure of the report: the JSON beside each figure div."""
    import json

    return [(spec.get("data", []), spec.get("layout", {})) for spec in map(json.loads, figure_jsons(doc))]


def figure_jsons(doc: Scan) -> list[str]:
    """The JSON text of every figure (``<script type="application/json" id="fig-N-json">``)."""
    return [body for (tag, a), body in script_tags(doc) if a.get("id", "").endswith("-json")]


def script_tags(doc: Scan) -> list[tuple[tuple[str, dict], str]]:
    """Every script element's (tag, attributes) with its body, in document order."""
    tags = [t for t in doc.tags if t[0] == "script"]
    return list(zip(tags, doc.scripts))


def array(value):
    """A plotly JSON array: a list, or plotly's typed-array form {"dtype", "bdata", "shape"}."""
    import base64

    import numpy as np

    if isinstance(value, dict) and "bdata" in value:
        a = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        if "shape" in value:
            a = a.reshape([int(n) for n in str(value["shape"]).split(",")])
        return a
    return np.asarray(value, dtype=float)
