"""Logging in on one page: name and token, the login kept in the browser's localStorage, logging out."""

from __future__ import annotations

import logging
from collections.abc import Callable

from annotate.app.tab import Tab
from annotate.db.store import Annotator, AuthError

log = logging.getLogger(__name__)

STORAGE_KEY = "s3dsg-annotate-login"  # the browser's localStorage key for the kept login
RESUME_TIMEOUT_S = 5.0


class Login:
    """Who is at the page; `entered` and `left` are what the rest of the page does on login and logout."""

    def __init__(self, tab: Tab, entered: Callable[[], None], left: Callable[[], None]) -> None:
        self.tab, self.page, self.store = tab, tab.page, tab.store
        self._entered, self._left = entered, left
        self._key: str | None = None  # the browser's login key

    def kept_key(self) -> str | None:
        """The login key the browser kept, if it has one (it may block storage, or have left)."""
        client = self.tab.client
        try:
            return client.local_storage.get_item(STORAGE_KEY, timeout=RESUME_TIMEOUT_S)
        except (TimeoutError, RuntimeError) as exc:
            log.info("client %s: no kept login (%s)", client.client_id, exc)
            return None

    def login(self, name: str | None = None, token: str | None = None) -> bool:
        """Name and token (default: what the page's boxes hold); a wrong pair writes nothing."""
        if self.tab.annotator is not None:
            return True  # a second click on "Log in" before the page changed
        name = (self.page.name.value if name is None else name).strip()
        token = (self.page.token.value if token is None else token).strip()
        if not name or not token:
            self.tab.login_note("⚠ enter your name and token")
            return False
        try:
            who = self.store.authenticate(name, token)
        except AuthError as exc:
            self.tab.login_note(f"⚠ {exc}")
            return False
        key = self.store.open_session(who)
        self.tab.client.local_storage.set_item(STORAGE_KEY, key)  # a reload, or a restart, keeps the login
        self._enter(who, key)
        return True

    def resume(self, key: str) -> bool:
        if self.tab.annotator is not None:
            return True  # logged in by hand while the browser's answer was on its way
        who = self.store.resume_session(key)
        if who is None:
            self.tab.client.local_storage.remove_item(STORAGE_KEY)
            self.tab.login_note("Your kept login has ended: log in again.")
            return False
        self._enter(who, key)
        return True

    def logout(self) -> None:
        if self._key is not None:
            self.store.end_session(self._key)
        self.tab.client.local_storage.remove_item(STORAGE_KEY)
        name = self.tab.annotator.name if self.tab.annotator else ""
        self.tab.annotator, self._key = None, None
        self._left()
        self.page.main.visible = False
        self.page.login_folder.visible = True
        self.tab.login_note(f"Logged out{' ' + name if name else ''}.")
        self.tab.flush()

    def _enter(self, who: Annotator, key: str) -> None:
        self.tab.annotator, self._key = who, key
        self.page.token.value = ""  # no token left on the page
        self.page.login_folder.visible = False
        self.page.main.visible = True
        self.page.who.content = f"logged in as **{who.name}** · scene `{self.tab.scene_id}`"
        self._entered()
