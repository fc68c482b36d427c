"""The visible text of a report page, for tests that read the HTML as a reviewer would."""

import html as _html
import re


def html_text(html: str) -> str:
    """Text of an HTML report: tags (and embedded figures) dropped, entities decoded,
    whitespace collapsed to single spaces."""
    html = re.sub(r'src="data:[^"]*"', "", html)
    return re.sub(r"\s+", " ", _html.unescape(re.sub(r"<[^>]+>", " ", html)))


def page_text(path) -> str:
    """:func:`html_text` of the file at ``path``."""
    with open(path, encoding="utf-8") as f:
        return html_text(f.read())


def table_after(html: str, sid: str) -> list[list[str]]:
    """Cell texts (rows of ``<td>``) of the first table after the element ``id="sid"``."""
    part = html[html.index(f'id="{sid}"'):]
    body = re.search(r"<table id=\"table-\d+\">(.*?)</table>", part, re.S).group(1)
    rows = [[_html.unescape(re.sub(r"<[^>]+>", "", c)) for c in
             re.findall(r"<td[^>]*>(.*?)</td>", tr, re.S)]
            for tr in re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S)]
    return [r for r in rows if r]
