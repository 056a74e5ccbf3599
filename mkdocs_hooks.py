"""MkDocs hooks of the docs site (mkdocs.yml ``hooks``): the docstrings' Sphinx roles
(``:func:`name```, ``:class:``, ...) rendered as the plain code they name."""

import re

_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj):(<code>)")


def on_page_content(html, page, config, files):
    return _ROLE.sub(r"\1", html)
