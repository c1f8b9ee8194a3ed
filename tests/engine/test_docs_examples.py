"""The Python examples in docs/*.md run as written (from the repository root), and each checks
what it shows with an ``assert``: an example that only prints proves nothing when it runs."""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = [(doc.name, i, code) for doc in sorted((ROOT / "docs").glob("*.md"))
            for i, code in enumerate(re.findall(r"```python\n(.*?)```", doc.read_text(), re.S))]


def test_docs_have_examples():
    assert any(name == "embedding.md" for name, _, _ in EXAMPLES)


@pytest.mark.parametrize("name, index, code", EXAMPLES, ids=[f"{n}-{i}" for n, i, _ in EXAMPLES])
def test_doc_example_runs_and_checks_its_result(name, index, code, capsys):
    assert re.search(r"^assert ", code, re.M), f"docs/{name}, example {index}: no assert of what it shows"
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        # dont_inherit: the example runs as written, not under this module's "from __future__ import annotations"
        exec(compile(code, f"{name}[{index}]", "exec", dont_inherit=True), {"__name__": "__doc_example__"})
    finally:
        os.chdir(cwd)


def test_the_walkthroughs_listing_of_rate_limiter_is_its_source():
    # docs/extending.md shows RateLimiter's code (its docstring shortened with "..."): every
    # code line of the listing is a line of the real class, so the listing cannot drift
    import inspect

    from blockrun.blocks.discrete import RateLimiter, _RateLimiterParams
    text = (ROOT / "docs" / "extending.md").read_text()
    listing = re.search(r"```py\n(\s*class _RateLimiterParams.*?)```", text, re.S).group(1)
    source = {line.strip() for obj in (RateLimiter, _RateLimiterParams) for line in inspect.getsource(obj).splitlines()}
    code = [line.strip() for line in listing.splitlines()
            if line.strip() and "..." not in line and not line.strip().startswith(('"""', "``", "Ports:"))]
    assert len(code) > 15
    assert [line for line in code if line not in source] == []
