"""MkDocs hook: the site takes a few files from outside docs/ as they are, so that they are
written once: the shipped campaigns' REPORT.md and figures (data/vot2016-n4096/ and
data/vot2016-n1024/, written by
``bagnold-analysis report``) and the analysis notebook with its stored outputs (rendered by
mkdocs-jupyter, not executed). Each keeps its repository path as its page path, so a link that
works from the README (``data/vot2016-n1024/REPORT.md``) works from a page at the site's root."""

from __future__ import annotations

from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

#: files outside docs/ that the site carries, as globs from the repository root
EXTERNAL = (
    "data/vot2016-n4096/REPORT.md",
    "data/vot2016-n4096/*.png",
    "data/vot2016-n1024/REPORT.md",
    "data/vot2016-n1024/*.png",
    "notebooks/analysis_walkthrough.ipynb",
)


@event_priority(100)  # before mkdocs-jupyter's on_files, which must see the notebook
def on_files(files, config):
    root = Path(config.config_file_path).parent
    for pattern in EXTERNAL:
        for path in sorted(root.glob(pattern)):
            # a File of the repository root as its source folder, not File.generated: the
            # notebook's wrapper (mkdocs-jupyter) reads the source path from the folder
            files.append(File(path.relative_to(root).as_posix(), str(root), config.site_dir,
                              config.use_directory_urls))  # fmt: skip
    return files
