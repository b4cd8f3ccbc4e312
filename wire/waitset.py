"""A lean wait on a fixed set of subscriptions: the hot path of the lockstep loop.

rclpy's executors rebuild their wait set from every entity of the node
(parameter services, timers, guard conditions) on each ``spin_once``; on this
machine that costs several hundred microseconds per message, more than the
whole controller update. The lockstep protocol needs one thing only: "block
until one of these subscriptions has data, then take it". This class does
that with rclpy's own wait-set primitive (the one ``rclpy.wait_for_message``
uses), keeping the executor for everything else (parameter services), which
callers spin when the hot path is idle.

The SIGINT guard condition of rclpy's signal handler is in the set, so
Ctrl-C wakes a waiting loop; so are the caller's own guard conditions
(``guards``), e.g. the stop guard of :mod:`interarea.controllers.stopsignals`.
"""

from __future__ import annotations

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerGuardCondition


class SubscriptionWaiter:
    """Block on a few subscriptions and take what they have.

    Parameters
    ----------
    node : rclpy.node.Node
    subscriptions : list of rclpy.subscription.Subscription
        Their callbacks are not called; :meth:`wait` returns the messages.
    guards : list of rclpy.guard_condition.GuardCondition, optional
        More conditions that end a wait when triggered.
    """

    def __init__(self, node, subscriptions, guards=()):
        self._subs = list(subscriptions)
        self._by_ptr = {s.handle.pointer: s for s in self._subs}
        self._sigint = SignalHandlerGuardCondition(context=node.context)
        self._guards = [self._sigint] + list(guards)
        self._ws = _rclpy.WaitSet(len(self._subs), len(self._guards), 0, 0, 0, 0, node.context.handle)

    def wait(self, timeout_s: float | None) -> list:
        """Wait up to ``timeout_s`` (None: forever) and take every ready message.

        Returns
        -------
        list of (subscription, message)
            In the order taken; empty on timeout or on a signal.
        """
        ws = self._ws
        ws.clear_entities()
        for s in self._subs:
            ws.add_subscription(s.handle)
        for g in self._guards:
            ws.add_guard_condition(g.handle)
        ws.wait(-1 if timeout_s is None else max(0, int(timeout_s * 1e9)))
        out = []
        for ptr in ws.get_ready_entities("subscription"):
            s = self._by_ptr.get(ptr)
            if s is None:
                continue
            while True:
                taken = s.handle.take_message(s.msg_type, s.raw)
                if taken is None:
                    break
                out.append((s, taken[0]))
        return out

    def destroy(self) -> None:
        self._sigint.destroy()
