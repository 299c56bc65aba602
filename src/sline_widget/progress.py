"""Progress bars for steps that take longer than a second (tqdm picks the notebook or terminal form)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress(items: Iterable[T], desc: str, total: int | None = None, show: bool = True) -> Iterator[T]:
    """Iterate `items`, drawing a bar once the loop has run for a second (tqdm's `delay`)."""
    if not show:
        yield from items
        return
    from tqdm.auto import tqdm

    yield from tqdm(items, desc=desc, total=total, delay=1.0, leave=False, dynamic_ncols=True)
