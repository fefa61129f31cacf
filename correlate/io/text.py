"""Text files as lab software writes them: encodings and line ends.

DAQ software on Windows writes the system code page (windows-1252 in Western
Europe and the Americas), older tools ISO-8859-1, newer ones UTF-8 (often with
a byte-order mark), and a few UTF-16.  :func:`decode` tries them in the order
that cannot mistake one for another:

1. a byte-order mark (UTF-8, UTF-16 LE/BE) says the encoding;
2. UTF-16 without a mark is recognised by its NUL bytes;
3. UTF-8 (which fails on single-byte text with accents);
4. windows-1252, before ISO-8859-1: both map 0xA0-0xFF alike, but
   windows-1252 gives 0x80-0x9F printable characters (``€ „ … – ™``) where
   ISO-8859-1 has C1 control codes (0x85 is NEL, a line break for
   :meth:`str.splitlines`);
5. ISO-8859-1, which decodes any byte (the five bytes windows-1252 leaves
   undefined end here).

Lines are split on CR/LF, CR or LF only (:func:`split_lines`), never on the
other characters :meth:`str.splitlines` treats as line breaks (NEL, form
feed, the Unicode separators), which can sit inside a comment.
"""

from __future__ import annotations

import codecs

from ..errors import InputError

#: Encodings tried in order when the file does not say (see the module docstring).
FALLBACK_ENCODINGS = ("utf-8", "cp1252", "latin-1")

_BOMS = (
    (codecs.BOM_UTF8, "utf-8-sig"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
)


def sniff_encoding(data: bytes) -> str | None:
    """The encoding a byte-order mark or the NUL pattern of UTF-16 names, else None."""
    for bom, name in _BOMS:
        if data.startswith(bom):
            return name
    head = data[:4096]
    if len(head) >= 4 and head.count(0) >= len(head) // 4:
        # ASCII text in UTF-16 has a NUL in every other byte: odd ones for LE, even for BE
        odd, even = head[1::2].count(0), head[0::2].count(0)
        if odd > 3 * even:
            return "utf-16-le"
        if even > 3 * odd:
            return "utf-16-be"
    return None


def decode(data: bytes, source=None, encoding: str | None = None) -> tuple[str, str]:
    """Decode a text file; returns ``(text, encoding used)``.

    Parameters
    ----------
    data : bytes
    source : path, optional
        For error messages.
    encoding : str, optional
        The encoding the user names; the order above when omitted.

    Raises
    ------
    InputError
        When the named encoding (or a byte-order mark's) cannot decode the bytes.
    """
    if encoding:
        try:
            return data.decode(encoding), encoding
        except (UnicodeDecodeError, LookupError) as exc:
            raise InputError(
                f"cannot decode as {encoding} ({exc.reason if isinstance(exc, UnicodeDecodeError) else exc})",
                source=source,
                expected="the encoding= option naming the file's encoding",
            ) from None
    sniffed = sniff_encoding(data)
    if sniffed is not None:
        try:
            return data.decode(sniffed), sniffed
        except UnicodeDecodeError as exc:
            raise InputError(
                f"the byte-order mark says {sniffed} but byte {exc.start} cannot be decoded",
                source=source,
                expected=f"a complete {sniffed} text file",
            ) from None
    for name in FALLBACK_ENCODINGS:
        try:
            return data.decode(name), name
        except UnicodeDecodeError:
            continue
    raise AssertionError("latin-1 decodes every byte")  # pragma: no cover


def split_lines(text: str) -> list[str]:
    """Lines split on CR/LF, CR or LF only; no empty last line for a final line end."""
    lines = normalise_line_ends(text).split("\n")  # str.split runs at C speed, a regex split does not
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def normalise_line_ends(text: str) -> str:
    """CR/LF and lone CR turned into LF (other characters are left alone)."""
    if "\r" not in text:
        return text
    return text.replace("\r\n", "\n").replace("\r", "\n")
