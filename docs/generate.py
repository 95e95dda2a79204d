"""Writes the generated pages of the docs (``docs/generated/``) from the code.

Usage: ``python docs/generate.py`` (a test checks that the pages are current).
"""

import pathlib

from jaxbez.solver._config import options_reference

HERE = pathlib.Path(__file__).parent


def main() -> None:
    out = HERE / "generated" / "options.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text(options_reference())
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
