"""Screen text is spaced by its glyphs' advances (no widened letter pairs)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np

from motorlab.display import Display


def _ink_columns(surface) -> np.ndarray:
    import pygame

    return np.flatnonzero(pygame.surfarray.array3d(surface).max(axis=(1, 2)) > 0)


def test_words_on_a_screen_are_as_wide_as_their_glyph_advances():
    d = Display((1280, 720), headless=True)
    try:
        for word in ("activator", "Thank", "Rename"):
            d.clear()
            d.text(word)
            d.text(word)  # drawn twice in place: the same pixels
            cols = _ink_columns(d.surface)
            font = d._font
            metrics = font.get_metrics(word)
            # ink from the first glyph's left bearing to the last glyph's right edge
            expected = sum(m[4] for m in metrics[:-1]) + metrics[-1][1] - metrics[0][0]
            assert abs((cols[-1] - cols[0] + 1) - expected) <= 2, (word, cols[-1] - cols[0] + 1, expected)
    finally:
        d.close()
