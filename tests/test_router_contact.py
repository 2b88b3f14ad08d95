"""The gateway's contact with its router (sans-I/O): an outage holds requeues and extends leases after."""

from placectl.gateway.router_contact import Contact, RouterContact

A, B = frozenset({"a"}), frozenset({"b"})


def test_a_gateway_that_never_had_a_router_serves_as_usual() -> None:
    contact = RouterContact()
    assert [contact.observe(frozenset()) for _ in range(3)] == [Contact.SERVE] * 3


def test_losing_the_router_holds_until_one_is_back_then_extends_once() -> None:
    contact = RouterContact()
    assert contact.observe(A) is Contact.SERVE
    assert contact.observe(frozenset()) is Contact.HOLD
    assert contact.observe(frozenset()) is Contact.HOLD
    assert contact.observe(B) is Contact.EXTEND
    assert contact.observe(B) is Contact.SERVE


def test_the_same_router_back_after_an_outage_extends_too() -> None:
    contact = RouterContact()
    contact.observe(A)
    contact.observe(frozenset())
    assert contact.observe(A) is Contact.EXTEND


def test_a_router_restarted_between_two_looks_has_a_new_id_and_extends() -> None:
    contact = RouterContact()
    contact.observe(A)
    assert contact.observe(B) is Contact.EXTEND
    assert contact.observe(A | B) is Contact.SERVE  # a second router joined: B is still there
