"""The gallery's image scraper: musculo draws plain matplotlib Figures, without pyplot."""

from __future__ import annotations


class FigureScraper:
    """Collects the matplotlib Figures an example leaves in its namespace.

    musculo draws plain ``Figure``s, without pyplot, so sphinx-gallery's own
    scraper (which asks pyplot) would not see them.
    """

    def __init__(self):
        self.seen: set[tuple[str, int]] = set()

    def __repr__(self):  # sphinx-gallery compares configurations by their repr
        return "FigureScraper()"

    def __call__(self, block, block_vars, gallery_conf):
        from matplotlib.figure import Figure
        from sphinx_gallery.scrapers import figure_rst

        figures = [
            v
            for v in block_vars["example_globals"].values()
            if isinstance(v, Figure) and (block_vars["src_file"], id(v)) not in self.seen
        ]
        paths = []
        for fig, path in zip(figures, block_vars["image_path_iterator"], strict=False):
            fig.savefig(path, dpi=80)
            self.seen.add((block_vars["src_file"], id(fig)))
            paths.append(path)
        return figure_rst(paths, gallery_conf["src_dir"])
