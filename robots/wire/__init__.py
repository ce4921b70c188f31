"""The wire layer both sides import: message schemas (``schemas``), the key layout
(``topics``) and the receipt mailboxes (``mailboxes``). No Zenoh here: the sessions are the
server's (``server.net.transport``) and the app layer's.
"""
