"""Robot description files read safely: the one-line error of a URDF, SRDF or mesh file that
cannot be used (:class:`UrdfError`), and XML parsed strictly by lxml with every document type or
entity declaration refused before parsing (entities are never expanded; UTF-16/32 text too)."""

import re

__all__ = ["UrdfError", "refuse_dtd", "parse_xml"]

_DTD = re.compile(rb"<!\s*(DOCTYPE|ENTITY|ELEMENT|ATTLIST|NOTATION)", re.IGNORECASE)


class UrdfError(ValueError):
    """A URDF that cannot be used: ``"{file}: {element}: {what}"``, always one line."""

    def __init__(self, file: str, element: str, what: str):
        self.file, self.element = str(file), str(element)
        self.what = " ".join(str(what).split())
        super().__init__(f"{self.file}: {self.element}: {self.what}")


def refuse_dtd(raw: bytes, file: str) -> None:
    """Refuses any document type declaration, in UTF-8/ASCII or UTF-16/32 text, before parsing."""
    texts = [raw]
    for bom, codec in ((b"\xff\xfe\x00\x00", "utf-32"), (b"\x00\x00\xfe\xff", "utf-32"),
                       (b"\xff\xfe", "utf-16"), (b"\xfe\xff", "utf-16")):
        if raw.startswith(bom):
            texts.append(raw.decode(codec, errors="replace").encode("utf-8"))
            break
    if b"\x00" in raw[:64] and len(texts) == 1:
        for codec in ("utf-16-le", "utf-16-be"):
            texts.append(raw.decode(codec, errors="replace").encode("utf-8"))
    for text in texts:
        match = _DTD.search(text)
        if match:
            line = text[: match.start()].count(b"\n") + 1
            raise UrdfError(file, f"line {line}", f"XML with a document type or entity declaration "
                            f"({match.group(0).decode()!r}) is refused; entities are never expanded")


def parse_xml(raw: bytes, file: str):
    try:
        from lxml import etree
    except ImportError:
        raise UrdfError(file, "<file>", "reading URDF and SRDF files needs the optional package lxml "
                        "(pip install 'growpath[urdf]')") from None

    refuse_dtd(raw, file)
    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True, huge_tree=False,
                             remove_comments=True, remove_pis=True, remove_blank_text=True)
    try:
        root = etree.fromstring(raw, parser=parser)
    except etree.XMLSyntaxError as exc:
        raise UrdfError(file, f"line {exc.lineno}" if exc.lineno else "<document>", f"malformed XML: {exc.msg}") from None
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:  # pragma: no cover - caught above
        raise UrdfError(file, "<document>", "XML with a document type declaration is refused")
    return root
