"""Messages and transport between byogg nodes on zenoh (``docs/nodes.md``).

The layer below the stages: the ``remote`` depth estimator and grasp generator use it to call a perception
node, and :mod:`byogg.nodes` builds the nodes on it. zenoh (the ``net`` extra) is imported only when a
session opens; the messages themselves need numpy alone.
"""
