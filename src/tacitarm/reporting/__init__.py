"""Reports: experiments' data written as text, JSON, CSV, HTML and figures.

The floor above :mod:`tacitarm.experiments`: an experiment computes and returns
data (``Report``: its records and its document); this
package writes it.

- :mod:`tacitarm.reporting.text`: :func:`to_text` (each result class's
  fixed-width layout), :func:`to_json`, :func:`to_csv`, and the claims'
  summary line and JSON;
- :mod:`tacitarm.reporting.paper`: the reproduction's page (``report.html``);
- :mod:`tacitarm.reporting.reproduce`: ``tacitarm reproduce``'s pipelines, from
  one table to :func:`reproduce_all`, which a script can call;
- :mod:`tacitarm.reporting.atlas`: the stability atlas's pipeline and page.
"""

from tacitarm.reporting.reproduce import reproduce_all
from tacitarm.reporting.text import (
    LAYOUTS,
    claims_summary,
    claims_to_json,
    to_csv,
    to_json,
    to_text,
)

__all__ = [
    "LAYOUTS",
    "claims_summary",
    "claims_to_json",
    "reproduce_all",
    "to_csv",
    "to_json",
    "to_text",
]
