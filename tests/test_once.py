"""`Once`: a reading of a received object done once per object, by identity, bounded."""

from __future__ import annotations

from companion.net.once import Once


def test_the_same_object_is_read_once_an_equal_other_object_again_and_memory_stays_bounded() -> None:
    reads: list[list[int]] = []

    def read(part: list[int]) -> int:
        reads.append(part)
        return sum(part)

    once = Once(read, limit=3)
    shared = [1, 2, 3]
    assert once(shared) == once(shared) == 6 and len(reads) == 1  # every node reading one message
    assert once([1, 2, 3]) == 6 and len(reads) == 2  # an equal list received again: its own object
    for k in range(4):
        once([k])
    assert len(once._seen) <= 3
    assert once(shared) == 6 and len(reads) == 7  # forgotten when full, read again


def test_a_part_that_is_gone_cannot_be_mistaken_for_a_new_one_with_its_id() -> None:
    once = Once(len)
    for n in range(1000):  # short-lived lists often reuse an id; the held reference prevents it
        assert once([0] * (n % 7)) == n % 7
