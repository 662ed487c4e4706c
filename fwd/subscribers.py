"""What each subscriber connection holds, so the publisher can bound it per connection.

ZeroMQ hands the publisher every (un)subscription with the User-Id its connection was given at
the handshake (:mod:`fwd.zap`). When a connection ends, ZeroMQ returns each prefix it had sent
(accepted or refused) as an unsubscription *without* a User-Id. :meth:`Subscribers.release`
takes such a batch and finds the connections whose every prefix is in it, so an ended
connection's count goes with it. Two connections holding the same prefixes cannot be told
apart there: one record is dropped and its id joins the other's, so whichever of them is still
connected keeps the count it had (its next message claims the record).

In-process (``inproc://``) peers have no handshake and no User-Id; they share one record.

``version`` changes whenever what is held may have changed, so a reader of :meth:`prefixes`
(the publisher's "is anybody listening to this topic") can keep its answers until then.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

#: the User-Id of a peer that had no handshake (in-process)
IN_PROCESS = b""


@dataclass(eq=False)
class Connection:
    ids: set[bytes]
    accepted: set[bytes] = field(default_factory=set)
    #: refused prefixes ZeroMQ still keeps for it (up to the bound), returned when it ends
    refused: set[bytes] = field(default_factory=set)

    @property
    def held(self) -> set[bytes]:
        return self.accepted | self.refused


class Subscribers:
    """Records by User-Id, at most ``max_records`` (the oldest go first)."""

    def __init__(self, max_prefixes: int, max_records: int = 4096) -> None:
        self.max_prefixes = max_prefixes
        self.max_records = max_records
        self._by_id: dict[bytes, Connection] = {}
        #: bumped whenever an accepted prefix may have come or gone
        self.version = 0

    def __len__(self) -> int:
        """Connections holding a subscription (in-process peers count as one)."""
        return len({id(record) for record in self._by_id.values()})

    def accepted(self, user: bytes) -> int:
        record = self._by_id.get(user)
        return len(record.accepted) if record is not None else 0

    def holds(self, user: bytes, prefix: bytes) -> bool:
        record = self._by_id.get(user)
        return record is not None and prefix in record.accepted

    def prefixes(self) -> frozenset[bytes]:
        """Every accepted prefix some connection holds now."""
        return frozenset(prefix for record in self._by_id.values() for prefix in record.accepted)

    def accept(self, user: bytes, prefix: bytes) -> None:
        self._record(user).accepted.add(prefix)
        self.version += 1

    def refuse(self, user: bytes, prefix: bytes) -> None:
        record = self._record(user)
        if len(record.refused) < self.max_prefixes:
            record.refused.add(prefix)

    def cancel(self, user: bytes, prefix: bytes) -> None:
        """The connection's own unsubscription."""
        record = self._by_id.get(user)
        if record is None:
            return
        self._claim(user, record)
        self.version += 1
        record.accepted.discard(prefix)
        record.refused.discard(prefix)
        if not record.held:
            del self._by_id[user]

    def release(self, ended: Counter[bytes], final: bool = True) -> None:
        """Forget the connections that ended: ``ended`` counts the unsubscriptions without a
        User-Id that ZeroMQ returned (all of an ended connection's come together); what
        explains a connection is taken out of it. The largest fitting record first. When
        ``final``, what no record explains is an in-process peer's unsubscription, or a refused
        prefix past the bound; else it may still be an ended connection's first part."""
        self.version += 1
        records = sorted(((r, frozenset(r.held)) for r in {id(r): r for u, r in self._by_id.items()
                                                          if u != IN_PROCESS}.values()),
                         key=lambda item: len(item[1]), reverse=True)
        alike: dict[frozenset[bytes], list[Connection]] = {}
        for record, held in records:
            alike.setdefault(held, []).append(record)
        for record, held in records:
            if not held or any(ended[prefix] <= 0 for prefix in held):
                continue
            ended.subtract(held)
            alike[held].remove(record)
            self._drop(record, twin=alike[held][0] if alike[held] else None)
        shared = self._by_id.get(IN_PROCESS)
        if shared is not None and final:
            for prefix, count in ended.items():
                if count > 0:
                    shared.accepted.discard(prefix)
                    shared.refused.discard(prefix)
            if not shared.held:
                del self._by_id[IN_PROCESS]

    def _record(self, user: bytes) -> Connection:
        record = self._by_id.get(user)
        if record is None:
            if len(self._by_id) >= self.max_records:
                del self._by_id[next(iter(self._by_id))]
                self.version += 1
            record = self._by_id[user] = Connection({user})
        else:
            self._claim(user, record)
        return record

    def _claim(self, user: bytes, record: Connection) -> None:
        """``user`` is still connected: a record it shared with an ended twin is its own."""
        if len(record.ids) > 1:
            for other in record.ids - {user}:
                self._by_id.pop(other, None)
            record.ids = {user}

    def _drop(self, record: Connection, twin: Connection | None) -> None:
        for user in record.ids:
            if twin is None:
                self._by_id.pop(user, None)
            else:  # it may have been the twin that ended: either id may still speak
                self._by_id[user] = twin
        if twin is not None:
            twin.ids |= record.ids
