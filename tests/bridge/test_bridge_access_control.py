"""Access control through zenoh's own configuration: the repository's user/password example works and
a session without (or with wrong) credentials is refused by the router."""
from __future__ import annotations

import threading

import pytest

from piperack.bridge.session import open_session, session_config

from bridge_helpers import REPO, free_port, start_router, wait_for

pytestmark = pytest.mark.timeout(60)

ROUTER_CONFIG = 'config/zenoh/router_usrpwd.json5'
CLIENT_CONFIG = 'config/zenoh/client_usrpwd.json5'


@pytest.fixture
def router(processes, monkeypatch):
    monkeypatch.chdir(REPO)  # the example's dictionary_file is relative to the repository
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    start_router(processes, endpoint, config=ROUTER_CONFIG)
    return endpoint


def test_authorised_clients_exchange_data(router):
    config = session_config('client', (), (router,), config_file=CLIENT_CONFIG)
    with open_session(config) as subscriber_session, open_session(config) as publisher_session:
        got = threading.Event()
        sub = subscriber_session.declare_subscriber('joint_states', lambda s: got.set())
        wait_for(lambda: (publisher_session.put('joint_states', b'\x00\x01\x00\x00'), got.is_set())[1], 10,
                 'a sample through the authenticating router', period=0.05)
        sub.undeclare()


def test_unauthorised_clients_are_refused(router, tmp_path):
    wrong = tmp_path / 'wrong.json5'
    wrong.write_text('{transport: {auth: {usrpwd: {user: "monitor", password: "guess"}}}}')
    for config_file in ('', str(wrong)):
        with pytest.raises(ValueError, match='cannot open the zenoh session'):
            open_session(session_config('client', (), (router,), config_file=config_file, connect_timeout=1.0))
