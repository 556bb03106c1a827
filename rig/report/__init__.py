"""Report layer: one static, self-contained HTML page of a dataset or a sweep."""

from ._build import write_report
from ._common import failure_section
from ._html import image, page, section

__all__ = ["write_report", "failure_section", "image", "page", "section"]
