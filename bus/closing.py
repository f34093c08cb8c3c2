"""The closing every resource of the seam shares: :class:`Closing`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Self

__all__ = ["Closing"]


class Closing(ABC):
    """A resource released by :meth:`close`, and a context manager that closes it: ``with
    Link.open(...) as link:`` closes the link however the block is left."""

    @abstractmethod
    def close(self) -> None:
        """Release what it holds (sessions, subscriptions); once."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
