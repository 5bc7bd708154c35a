"""
The node's test of a message's copies (one sample, two subscriptions) against a new publication.

rclpy gives each callback the sample's MessageInfo; the node keys its recent messages on it.
"""

from ros_harness import require_ros

require_ros()

from std_msgs.msg import String  # noqa: E402

from mpa_planner.ros.node_inputs import _sample_key  # noqa: E402
from mpa_planner.app.throttle import RecentMessages  # noqa: E402


def test_a_sample_key_tells_copies_of_one_publish_from_equal_content_published_again():
    def info(stamp, number):  # rclpy's MessageInfo
        return {"source_timestamp": stamp, "received_timestamp": stamp + 5,
                "publication_sequence_number": number, "reception_sequence_number": None}

    a, b = String(data="A"), String(data="B")
    seen = RecentMessages(size=4)

    def once(msg, stamp, number):  # the first copy is new, the second is not
        key = _sample_key(msg, info(stamp, number))
        return seen.first(key) and not seen.first(key)

    # each publish comes twice (one copy per durability), the second one is a copy
    assert once(a, 100, 1)
    assert once(b, 200, 2)
    # A published again (A, B, A): a new sample of equal content, taken; and its copy is not
    assert once(a, 300, 3)
    # a re-delivery of an old sample by the middleware is a copy
    assert not seen.first(_sample_key(b, info(200, 2)))
    # without the sample's identity (an RMW that gives none), equal content is a copy
    assert seen.first(_sample_key(a)) and not seen.first(_sample_key(String(data="A"), {}))
    assert seen.first(_sample_key(b, {"source_timestamp": 0,
                                      "publication_sequence_number": None}))
