"""``tandem keys init DIR``: a CA, the router's certificate and one certificate + key per role
and pair (:mod:`server.net.keys`); ``tandem keys show DIR`` lists them with their expiry;
``tandem keys revoke DIR --pair P ROLE`` (or ``--serial HEX``) revokes one: a router started
or reloaded (SIGHUP) with DIR refuses it, and ``tandem keys init DIR --pair P`` issues the role
a fresh one."""

from __future__ import annotations

import argparse
from pathlib import Path

from server.net import keys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("keys", help="identities for --secure: a CA and a certificate per role")
    verbs = p.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    init = verbs.add_parser("init", help="create the CA (if absent) and the certificates")
    init.add_argument("dir", type=Path)
    init.add_argument("--pair", action="append", default=None,
                      help="a pair to issue role certificates for (repeatable; default 'default')")
    init.add_argument("--host", action="append", default=None,
                      help="a name or address clients reach the router at (repeatable; default "
                           f"{', '.join(keys.DEFAULT_HOSTS)})")
    init.add_argument("--days", type=float, default=keys.CERT_DAYS,
                      help=f"validity of the certificates (default {keys.CERT_DAYS} days)")
    init.add_argument("--renew", action="store_true",
                      help="re-issue existing certificates with the same CA (rotation)")
    init.set_defaults(func=run_init)
    show = verbs.add_parser("show", help="list the certificates under DIR")
    show.add_argument("dir", type=Path)
    show.set_defaults(func=run_show)
    revoke = verbs.add_parser("revoke", help="revoke one role certificate (a lost laptop's)")
    revoke.add_argument("dir", type=Path)
    revoke.add_argument("role", nargs="?", default=None,
                        help=f"with --pair: the role ({', '.join(keys.ROLES)})")
    revoke.add_argument("--pair", default=None, help="the pair of ROLE")
    revoke.add_argument("--serial", default=None, metavar="HEX",
                        help="instead of --pair P ROLE: the certificate's serial "
                             "(`tandem keys show`)")
    revoke.set_defaults(func=run_revoke)


def run_init(args: argparse.Namespace) -> int:
    if not (0 < args.days <= 10 * 365):
        raise ValueError(f"--days must be in (0, 3650]; got {args.days}")
    written = keys.init_keys(args.dir, args.pair or ["default"],
                             hosts=args.host or keys.DEFAULT_HOSTS, days=args.days,
                             renew=args.renew)
    for path in written:
        print(f"wrote {path}")
    print(f"{len(written)} certificates written; keep {args.dir / keys.CA_KEY} off the robots "
          "(it is needed only to issue certificates)")
    return 0


def run_show(args: argparse.Namespace) -> int:
    certs = sorted(args.dir.glob("*.crt")) + [
        c for c in sorted(args.dir.glob("*/*.crt")) if c.parent.name != keys.ISSUERS]
    if not certs:
        raise ValueError(f"no certificates under {args.dir}")
    gone = keys.revoked(args.dir)
    for path in certs:
        mark = "  REVOKED" if keys.serial_of(path) in gone else ""
        print(f"{path.relative_to(args.dir)}  {keys.describe(path)}{mark}")
    for serial, rec in sorted(gone.items()):
        print(f"revoked {rec['revoked_at']}: {rec['cn']} (serial {serial})")
    return 0


def run_revoke(args: argparse.Namespace) -> int:
    serial, cn = keys.revoke(args.dir, pair=args.pair, role=args.role, serial=args.serial)
    print(f"revoked {cn} (serial {serial}) in {args.dir / keys.REVOKED}")
    print(f"restart or reload (kill -HUP) every `tandem router --secure {args.dir}` to refuse "
          f"it; issue a fresh one with `tandem keys init {args.dir} --pair "
          f"{cn.split('/')[0]}`")
    return 0
