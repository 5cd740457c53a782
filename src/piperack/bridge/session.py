"""Opening a Zenoh session from piperack settings plus an optional zenoh JSON5 file (access control)."""
from __future__ import annotations

import json
from pathlib import Path

import zenoh

from piperack.bridge.config import zenoh_session_settings


def session_config(mode: str, listen: tuple[str, ...] = (), connect: tuple[str, ...] = (),
                   reconnect_period: float = 0.25, config_file: str = '',
                   connect_timeout: float = 5.0) -> zenoh.Config:
    """A zenoh.Config: ``config_file`` (zenoh's own JSON5: users/passwords, TLS) first, then ours on top.

    Raises ValueError if the file is missing or zenoh rejects it or a setting.  ``connect_timeout`` [s]
    bounds how long opening a client waits for a router.
    """
    if config_file:
        if not Path(config_file).is_file():
            raise ValueError(f'zenoh configuration file {config_file!r} not found')
        try:
            config = zenoh.Config.from_file(config_file)
        except zenoh.ZError as exc:
            raise ValueError(f'zenoh configuration file {config_file!r}: {exc}') from None
    else:
        config = zenoh.Config()
    for path, value in zenoh_session_settings(mode, listen, connect, reconnect_period, connect_timeout).items():
        try:
            config.insert_json5(path, json.dumps(value))
        except zenoh.ZError as exc:
            raise ValueError(f'zenoh setting {path}={value!r}: {exc}') from None
    return config


def open_session(config: zenoh.Config) -> zenoh.Session:
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise ValueError(f'cannot open the zenoh session: {exc}') from None
