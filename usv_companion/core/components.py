"""Connected components by union-find (path halving): the touching groups of obstacles
(`enclosing.touching_groups`) and the mergeable parts of a group (`merging.Merger`)."""

from __future__ import annotations


class DisjointSets:
    """The items 0..n-1, each in its own set until `union` joins two sets."""

    def __init__(self, n: int):
        self._parent = list(range(n))

    def find(self, i: int) -> int:
        """The representative of i's set."""
        parent = self._parent
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(self, i: int, j: int) -> None:
        self._parent[self.find(j)] = self.find(i)

    def groups(self) -> list[list[int]]:
        """The sets, each in increasing order, ordered by their smallest item."""
        out: dict[int, list[int]] = {}
        for i in range(len(self._parent)):
            out.setdefault(self.find(i), []).append(i)
        return sorted(out.values())
