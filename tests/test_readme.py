"""The README's Python example runs as written (from the repository root)."""
import re

from conftest import REPO


def test_readme_python_example_runs(tmp_path, monkeypatch, capsys):
    text = (REPO / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(REPO)
    code = code.replace('"out/figure.usdc"', repr(str(tmp_path / "figure.usdc")))
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "figure.usdc").is_file()
    assert "make demo" in text and "make test" in text
