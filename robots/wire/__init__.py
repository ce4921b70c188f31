"""The wire layer both sides import: message schemas (``schemas``), the key layout
(``topics``) and the receipt mailboxes (``mailboxes``). ``schemas`` is the messages' one public
surface; it re-exports ``fields``, ``robot_messages``, ``operator_messages``, ``server_messages``,
``world_messages``, ``validation`` and ``codec``. No Zenoh here: the sessions are the server's
(``server.net.transport``) and the app layer's.
"""
