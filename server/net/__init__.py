"""The Zenoh side of the wire: ``transport`` (sessions, config, ``Node``: a ``RobotLink``),
``keys`` (the CA and the role certificates) and ``acl`` (the access-control policy)."""
