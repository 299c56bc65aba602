"""Progress bars for steps that take longer than a second (tqdm picks the notebook or terminal form)."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

DELAY_S = 1.0


def progress(items: Iterable[T], desc: str, total: int | None = None, show: bool = True) -> Iterator[T]:
    """Iterate `items`, drawing a bar once the loop has run for a second.

    The bar is made only then, not with tqdm's own `delay`: the notebook form makes its ipywidgets (eleven
    comms) as soon as it is created, shown or not, and a step that ends within the second — the curvature of
    a decimated mesh while the user drags, say — would send them all to the browser for nothing.
    """
    if not show:
        yield from items
        return
    start = time.monotonic()
    bar = None
    try:
        for done, item in enumerate(items):
            if bar is None and time.monotonic() - start >= DELAY_S:
                from tqdm.auto import tqdm

                bar = tqdm(desc=desc, total=total, initial=done, leave=False, dynamic_ncols=True)
            yield item
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
