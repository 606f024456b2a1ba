"""rasr.__version__ is the C++ library's version (rasr/version.hpp)."""
import re

from conftest import SOURCE_DIR


def test_version_matches_the_header(rasr):
    header = (SOURCE_DIR / "include" / "rasr" / "version.hpp").read_text()
    parts = [re.search(rf"#define RASR_VERSION_{p} (\d+)", header).group(1) for p in ("MAJOR", "MINOR", "PATCH")]
    assert rasr.__version__ == ".".join(parts)
    assert re.fullmatch(re.escape(rasr.__version__) + r" \(git ([0-9a-f]{12}|unknown)\)", rasr.version())
