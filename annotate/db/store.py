"""The label database: SQLite in WAL mode, append-only, one event per annotator action.

Every add, edit, delete and undo appends an event; a label's state is its latest event, a
delete is a soft delete, and the events are the audit trail. Writes run one batch at a time
on one connection (`annotate.db.committer`), each in its own savepoint of a `BEGIN IMMEDIATE`
transaction shared with whatever else is waiting, so the duplicate check and the insert are
one step and nine annotators writing at once neither lose nor double a label nor wait for
nine commits. Reads use a connection per thread. Other processes wait for one another
through a busy timeout. Writes need an `Annotator`, which only `authenticate` (name and
token) or `resume_session` (a login kept in the browser) hand out.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import sqlite3
import threading
import time
import unicodedata
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from annotate.annotation_scene import AnnotationScene, SceneEntities
from annotate.db.committer import GroupCommitter
from annotate.db.live import LiveLabels
from s3dsg.entities import EntityId
from s3dsg.errors import InputError
from s3dsg.frames.canonicalize import MAX_PHRASE_CHARS, Canonicalizer, default_canonicalizer
from s3dsg.io import describe_validation_error

SCHEMA_VERSION = 1
BUSY_TIMEOUT_MS = 10_000
SYNCHRONOUS = "NORMAL"  # see `_connect`
MAX_NAME_CHARS = 64
TOKEN_BYTES = 18  # 24 url-safe characters
SCRYPT = {"n": 2**14, "r": 8, "p": 1}  # about 16 MiB and tens of ms per check: slow to guess

SCHEMA = """
CREATE TABLE IF NOT EXISTS annotators (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE, salt BLOB NOT NULL, token_hash BLOB NOT NULL,
    created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    key_hash BLOB PRIMARY KEY, annotator_id INTEGER NOT NULL REFERENCES annotators(id),
    created REAL NOT NULL, revoked INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS scenes (
    scene_id TEXT PRIMARY KEY, root TEXT NOT NULL, entities TEXT NOT NULL, registered REAL NOT NULL);
CREATE TABLE IF NOT EXISTS events (
    seq INTEGER PRIMARY KEY AUTOINCREMENT, at REAL NOT NULL,
    annotator_id INTEGER NOT NULL REFERENCES annotators(id), scene TEXT NOT NULL,
    label_uid TEXT, action TEXT NOT NULL
        CHECK (action IN ('add', 'edit', 'delete', 'restore', 'done', 'reopen')),
    subject TEXT NOT NULL, object TEXT, phrase TEXT, frame TEXT, known INTEGER,
    undoes INTEGER REFERENCES events(seq));
CREATE INDEX IF NOT EXISTS events_by_label ON events (annotator_id, scene, label_uid, seq);
CREATE INDEX IF NOT EXISTS events_by_scene ON events (scene, label_uid, seq);
CREATE INDEX IF NOT EXISTS events_by_uid ON events (label_uid, seq);
"""
LABEL_ACTIONS = ("add", "edit", "delete", "restore")
T = TypeVar("T")


class AuthError(InputError):
    """A wrong name, token or session."""


class DuplicateLabel(InputError):
    """The annotator already gave this relation (same person, target and frame)."""


@dataclass(frozen=True)
class Annotator:
    """A logged-in annotator: what every write needs."""

    id: int
    name: str


class Label(BaseModel):
    """One live label as its annotator last left it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    uid: str
    annotator: str
    scene: str
    subject: EntityId
    object: EntityId
    phrase: str
    frame: str
    known_frame: bool
    created: int  # sequence number of the event that added it
    updated: int  # sequence number of its latest event


def clean_phrase(phrase: str) -> str:
    """Whitespace collapsed; empty, over-long or control-character phrases refused (ValueError)."""
    phrase = " ".join(phrase.split())
    if not phrase:
        raise ValueError("is empty; describe the relation, e.g. 'talking to'")
    if len(phrase) > MAX_PHRASE_CHARS:
        raise ValueError(f"is longer than {MAX_PHRASE_CHARS} characters")
    if any(unicodedata.category(ch).startswith("C") for ch in phrase):
        raise ValueError("holds control characters")
    return phrase


class LabelInput(BaseModel):
    """What a page or a script sends for one label, checked before its ids meet the scene's."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    scene: str = Field(min_length=1, max_length=128)
    subject: EntityId
    object: EntityId
    phrase: Annotated[str, Field(max_length=4 * MAX_PHRASE_CHARS), AfterValidator(clean_phrase)]

    @classmethod
    def checked(cls, **fields: object) -> LabelInput:
        try:
            return cls(**fields)
        except ValidationError as exc:
            raise InputError(describe_validation_error(exc)) from None


class Event(BaseModel):
    """One row of the audit trail."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seq: int
    at: float
    annotator: str
    scene: str
    label_uid: str | None
    action: str
    subject: str
    object: str | None
    phrase: str | None
    frame: str | None
    undoes: int | None


class LabelStore:
    """The label database at `path`, created if missing; safe to share between threads."""

    def __init__(self, path: str | Path, canonicalizer: Canonicalizer | None = None) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder, not a label database")
        if not self.path.parent.is_dir():
            raise InputError(f"{self.path.parent}: no such folder for the label database")
        self._local = threading.local()
        self.canonicalizer = canonicalizer or default_canonicalizer()
        self._committer = GroupCommitter(self._connect)
        self._tables: dict[str, SceneEntities] = {}
        self._live_labels: LiveLabels[Label] = LiveLabels(_label_from_row)
        self._open_schema()

    # --- connections -----------------------------------------------------------------------

    def _connect(self) -> sqlite3.Connection:
        # check_same_thread off: the writer's connection is used by whichever caller leads a
        # batch (`GroupCommitter`), one at a time; readers keep one connection per thread
        conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None,
                               check_same_thread=False)  # fmt: skip
        conn.row_factory = sqlite3.Row
        conn.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        conn.execute("PRAGMA foreign_keys = ON")
        # NORMAL, not FULL: in WAL mode a commit is then written to the OS (not fsynced) before
        # it returns, so a crash or kill of the server loses nothing acknowledged; only a power
        # cut or an OS crash can lose the last commits before a checkpoint's fsync, and never
        # corrupts the file. FULL's fsync per commit made every add wait for the disk.
        conn.execute(f"PRAGMA synchronous = {SYNCHRONOUS}")
        return conn

    def _conn(self) -> sqlite3.Connection:
        """This thread's connection, for reads (writes go through `_write`)."""
        conn = getattr(self._local, "conn", None)
        if conn is None:
            conn = self._local.conn = self._connect()
        return conn

    def _open_schema(self) -> None:
        try:
            conn = self._conn()
            conn.execute("PRAGMA journal_mode = WAL")
            version = conn.execute("PRAGMA user_version").fetchone()[0]
            if version not in (0, SCHEMA_VERSION):
                raise InputError(f"{self.path}: label database version {version}, expected {SCHEMA_VERSION}")
            if version == 0:
                # executescript commits on its own; every statement is IF NOT EXISTS, so two
                # processes creating the same database at once agree
                conn.executescript(SCHEMA)
                conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        except sqlite3.DatabaseError as exc:
            raise InputError(f"{self.path}: not a label database ({exc})") from None

    def _write(self, job: Callable[[sqlite3.Connection], T]) -> T:
        """Run `job` in a write transaction (grouped with others waiting) and return once committed."""
        return self._committer.run(job)

    def close(self) -> None:
        self._committer.close()
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None

    # --- annotators and logins -------------------------------------------------------------

    def add_annotators(self, names: list[str]) -> dict[str, str]:
        """New accounts; returns each name's token, which is stored only hashed."""
        names = [check_name(n) for n in names]
        if len(set(names)) != len(names):
            raise InputError("an annotator name is given twice")
        tokens = {n: secrets.token_urlsafe(TOKEN_BYTES) for n in names}
        hashed = {
            n: (salt, hash_token(t, salt)) for n, t in tokens.items() for salt in [secrets.token_bytes(16)]
        }

        def job(c: sqlite3.Connection) -> None:
            taken = [n for n in names if c.execute("SELECT 1 FROM annotators WHERE name=?", (n,)).fetchone()]
            if taken:
                raise InputError(f"annotator already exists: {', '.join(taken)}")
            for name, (salt, token_hash) in hashed.items():
                c.execute(
                    "INSERT INTO annotators (name, salt, token_hash, created) VALUES (?, ?, ?, ?)",
                    (name, salt, token_hash, time.time()),
                )

        self._write(job)
        return tokens

    def reset_token(self, name: str) -> str:
        """A new token for an existing account (the old one stops working, as do its logins)."""
        token, salt = secrets.token_urlsafe(TOKEN_BYTES), secrets.token_bytes(16)
        token_hash = hash_token(token, salt)  # slow on purpose: not inside the transaction

        def job(c: sqlite3.Connection) -> None:
            row = c.execute("SELECT id FROM annotators WHERE name=?", (name,)).fetchone()
            if row is None:
                raise InputError(f"no annotator named '{name}'")
            c.execute("UPDATE annotators SET salt=?, token_hash=? WHERE id=?", (salt, token_hash, row[0]))
            c.execute("UPDATE sessions SET revoked=1 WHERE annotator_id=?", (row[0],))

        self._write(job)
        return token

    def annotator_names(self) -> list[str]:
        return [r[0] for r in self._conn().execute("SELECT name FROM annotators ORDER BY name")]

    def authenticate(self, name: str, token: str) -> Annotator:
        """The annotator whose name and token these are; AuthError otherwise."""
        row = (
            self._conn()
            .execute("SELECT id, salt, token_hash FROM annotators WHERE name=?", (name,))
            .fetchone()
        )
        if row is None or len(token) > 4 * TOKEN_BYTES:
            raise AuthError("wrong name or token")
        if not hmac.compare_digest(hash_token(token, row["salt"]), row["token_hash"]):
            raise AuthError("wrong name or token")
        return Annotator(row["id"], name)

    def open_session(self, annotator: Annotator) -> str:
        """A login key for the browser to keep, so a reload or a restart keeps one logged in."""
        key = secrets.token_urlsafe(32)
        self._write(
            lambda c: c.execute(
                "INSERT INTO sessions (key_hash, annotator_id, created) VALUES (?, ?, ?)",
                (session_hash(key), annotator.id, time.time()),
            )
        )
        return key

    def resume_session(self, key: str) -> Annotator | None:
        if not key or len(key) > 128:
            return None
        row = (
            self._conn()
            .execute(
                "SELECT a.id, a.name FROM sessions s JOIN annotators a ON a.id = s.annotator_id "
                "WHERE s.key_hash=? AND s.revoked=0",
                (session_hash(key),),
            )
            .fetchone()
        )
        return Annotator(row["id"], row["name"]) if row else None

    def end_session(self, key: str) -> None:
        self._write(
            lambda c: c.execute("UPDATE sessions SET revoked=1 WHERE key_hash=?", (session_hash(key),))
        )

    # --- scenes ----------------------------------------------------------------------------

    def register_scene(self, scene: AnnotationScene) -> None:
        """Keep the scene's entity table: labels are checked and aggregated against it."""
        table = scene.table()
        self._write(
            lambda c: c.execute(
                "INSERT OR REPLACE INTO scenes (scene_id, root, entities, registered) VALUES (?, ?, ?, ?)",
                (scene.scene_id, str(scene.root), table.model_dump_json(), time.time()),
            )
        )
        self._tables[scene.scene_id] = table

    def scene_ids(self) -> list[str]:
        return [r[0] for r in self._conn().execute("SELECT scene_id FROM scenes ORDER BY scene_id")]

    def scene_table(self, scene_id: str) -> SceneEntities:
        table = self._tables.get(scene_id)
        if table is None:
            row = self._conn().execute("SELECT entities FROM scenes WHERE scene_id=?", (scene_id,)).fetchone()
            if row is None:
                raise InputError(f"scene '{scene_id}' is not in the label database")
            table = self._tables[scene_id] = SceneEntities.model_validate_json(row[0])
        return table

    # --- labels ----------------------------------------------------------------------------

    def add_label(self, who: Annotator, scene: str, subject: str, object: str, phrase: str) -> Label:
        """A new label; bad input raises InputError and writes nothing."""
        phrase, frame, known = self._checked(scene, subject, object, phrase)
        uid = uuid.uuid4().hex

        def job(c: sqlite3.Connection) -> int:
            self._check_account(c, who)
            self._refuse_duplicate(c, who, scene, subject, object, frame, None)
            return self._append(c, who, scene, uid, "add", subject, object, phrase, frame, known)

        seq = self._write(job)
        return Label(
            uid=uid, annotator=who.name, scene=scene, subject=subject, object=object, phrase=phrase,
            frame=frame, known_frame=known, created=seq, updated=seq,
        )  # fmt: skip

    def edit_label(
        self, who: Annotator, uid: str, object: str | None = None, phrase: str | None = None
    ) -> Label:
        """Change a label's target or phrase."""

        def job(c: sqlite3.Connection) -> Label:
            self._check_account(c, who)
            old = self._live(c, who, uid)
            target = old.object if object is None else object
            text, frame, known = self._checked(
                old.scene, old.subject, target, old.phrase if phrase is None else phrase
            )
            self._refuse_duplicate(c, who, old.scene, old.subject, target, frame, uid)
            seq = self._append(c, who, old.scene, uid, "edit", old.subject, target, text, frame, known)
            update = {"object": target, "phrase": text, "frame": frame, "known_frame": known, "updated": seq}
            return old.model_copy(update=update)

        return self._write(job)

    def delete_label(self, who: Annotator, uid: str) -> None:
        def job(c: sqlite3.Connection) -> None:
            self._check_account(c, who)
            old = self._live(c, who, uid)
            self._append(c, who, old.scene, uid, "delete", old.subject, old.object, old.phrase, old.frame,
                         old.known_frame)  # fmt: skip

        self._write(job)

    def undo(self, who: Annotator, scene: str) -> str | None:
        """Take back the annotator's latest add, edit or delete in `scene`; what was undone, or None."""

        def job(c: sqlite3.Connection) -> str | None:
            self._check_account(c, who)
            last = c.execute(
                "SELECT * FROM events WHERE annotator_id=? AND scene=? AND action IN ('add','edit','delete') "
                "AND undoes IS NULL AND seq NOT IN (SELECT undoes FROM events WHERE undoes IS NOT NULL "
                "AND annotator_id=?) ORDER BY seq DESC LIMIT 1",
                (who.id, scene, who.id),
            ).fetchone()
            if last is None:
                return None
            before = c.execute(
                "SELECT * FROM events WHERE label_uid=? AND seq<? ORDER BY seq DESC LIMIT 1",
                (last["label_uid"], last["seq"]),
            ).fetchone()
            restore = before is not None and before["action"] != "delete"
            src = before if restore else last
            self._append(
                c, who, scene, last["label_uid"], "restore" if restore else "delete", src["subject"],
                src["object"], src["phrase"], src["frame"], bool(src["known"]), undoes=last["seq"],
            )  # fmt: skip
            return (
                f"{last['action']} of {last['subject']} {last['frame']} {last['object']} ('{last['phrase']}')"
            )

        return self._write(job)

    def labels(self, who: Annotator, scene: str) -> list[Label]:
        """The annotator's own live labels in `scene`, oldest first (kept up to date by `LiveLabels`)."""
        return self._live_labels.labels(self._conn(), who.id, scene)

    def all_labels(self, scene: str | None = None) -> list[Label]:
        """Every annotator's live labels (for aggregation, agreement and export)."""
        if scene is None:
            return self._current(self._conn(), "1=1", ())
        return self._current(self._conn(), "e.scene=?", (scene,))

    def events(self) -> list[Event]:
        rows = self._conn().execute(
            "SELECT e.*, a.name AS annotator FROM events e "
            "JOIN annotators a ON a.id = e.annotator_id ORDER BY seq"
        )
        return [Event(**{k: r[k] for k in Event.model_fields}) for r in rows]

    # --- people done -----------------------------------------------------------------------

    def set_done(self, who: Annotator, scene: str, subject: str, done: bool = True) -> None:
        table = self.scene_table(scene)
        if not any(e.id == subject and e.human for e in table.entities):
            raise InputError(f"scene {scene}: no person '{subject}'")

        def job(c: sqlite3.Connection) -> None:
            self._check_account(c, who)
            self._append(c, who, scene, None, "done" if done else "reopen", subject, None, None, None, None)

        self._write(job)

    def done(self, who: Annotator, scene: str) -> set[str]:
        """The people the annotator has marked done in `scene`."""
        rows = self._conn().execute(
            "SELECT subject, action FROM events WHERE seq IN (SELECT MAX(seq) FROM events "
            "WHERE annotator_id=? AND scene=? AND action IN ('done','reopen') GROUP BY subject)",
            (who.id, scene),
        )
        return {r["subject"] for r in rows if r["action"] == "done"}

    def progress(self) -> list[tuple[str, str, int, int, int]]:
        """(annotator, scene, live labels, people done, people in the scene) for every pair."""
        conn = self._conn()
        out = []
        for scene in self.scene_ids():
            people = sum(e.human for e in self.scene_table(scene).entities)
            labels = Counter(label.annotator for label in self.all_labels(scene))
            for row in conn.execute("SELECT id, name FROM annotators ORDER BY name"):
                who = Annotator(row["id"], row["name"])
                out.append((who.name, scene, labels.get(who.name, 0), len(self.done(who, scene)), people))
        return out

    # --- helpers ---------------------------------------------------------------------------

    def _checked(self, scene: str, subject: str, object: str, phrase: str) -> tuple[str, str, bool]:
        """The cleaned phrase and its frame, after checking ids against the scene."""
        phrase = LabelInput.checked(scene=scene, subject=subject, object=object, phrase=phrase).phrase
        table = self.scene_table(scene)
        kinds = {e.id: e.human for e in table.entities}
        if not kinds.get(subject, False):
            raise InputError(f"scene {scene}: no person '{subject}'")
        if object not in kinds:
            raise InputError(f"scene {scene}: no entity '{object}'")
        if object == subject:
            raise InputError("a relation needs a target other than the person")
        result = self.canonicalizer(phrase)
        return phrase, result.frame, result.known

    def _check_account(self, c: sqlite3.Connection, who: Annotator) -> None:
        if not isinstance(who, Annotator) or c.execute("SELECT 1 FROM annotators WHERE id=? AND name=?",
                                                       (who.id, who.name)).fetchone() is None:  # fmt: skip
            raise AuthError("not logged in")

    def _refuse_duplicate(
        self, c: sqlite3.Connection, who: Annotator, scene: str, subject: str, object: str, frame: str,
        uid: str | None,
    ) -> None:  # fmt: skip
        for label in self._current(c, "e.annotator_id=? AND e.scene=? AND e.subject=? AND e.object=?",
                                   (who.id, scene, subject, object)):  # fmt: skip
            if label.frame == frame and label.uid != uid:
                raise DuplicateLabel(f"already labelled: {subject} {frame} {object} ('{label.phrase}')")

    def _live(self, c: sqlite3.Connection, who: Annotator, uid: str) -> Label:
        found = self._current(c, "e.annotator_id=? AND e.label_uid=?", (who.id, uid))
        if not found:
            raise InputError(f"no label {uid!r} of yours")  # another's label looks the same as none
        return found[0]

    def _append(
        self, c: sqlite3.Connection, who: Annotator, scene: str, uid: str | None, action: str, subject: str,
        object: str | None, phrase: str | None, frame: str | None, known: bool | None,
        undoes: int | None = None,
    ) -> int:  # fmt: skip
        cursor = c.execute(
            "INSERT INTO events (at, annotator_id, scene, label_uid, action, subject, object, phrase, frame, "
            "known, undoes) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (time.time(), who.id, scene, uid, action, subject, object, phrase, frame, known, undoes),
        )
        return int(cursor.lastrowid)

    @staticmethod
    def _current(c: sqlite3.Connection, where: str, args: tuple) -> list[Label]:
        """Labels whose latest event matching `where` is not a delete."""
        rows = c.execute(
            "SELECT e.*, a.name AS annotator, "
            "  (SELECT MIN(f.seq) FROM events f WHERE f.label_uid = e.label_uid) AS created "
            "FROM events e JOIN annotators a ON a.id = e.annotator_id "
            f"WHERE e.label_uid IS NOT NULL AND {where} AND e.action != 'delete' "
            "  AND e.seq = (SELECT MAX(g.seq) FROM events g WHERE g.label_uid = e.label_uid) "
            "ORDER BY created",
            args,
        )
        return [_label_from_row(r, r["created"]) for r in rows]


def _label_from_row(r: sqlite3.Row, created: int) -> Label:
    # Rows were checked on their way in (`_checked`), so they are not validated again
    # (`model_construct`): the annotator re-reads labels after every add.
    return Label.model_construct(
        uid=r["label_uid"], annotator=r["annotator"], scene=r["scene"], subject=r["subject"],
        object=r["object"], phrase=r["phrase"], frame=r["frame"], known_frame=bool(r["known"]),
        created=created, updated=r["seq"],
    )  # fmt: skip


def check_name(name: str) -> str:
    name = name.strip()
    if not name or len(name) > MAX_NAME_CHARS or not all(ch.isalnum() or ch in "-_." for ch in name):
        raise InputError(f"annotator name {name!r}: 1 to {MAX_NAME_CHARS} letters, digits, '-', '_' or '.'")
    return name


def hash_token(token: str, salt: bytes) -> bytes:
    # scrypt (stdlib) rather than a bare hash: tokens are short enough to be worth slowing down
    return hashlib.scrypt(token.encode("utf-8"), salt=salt, dklen=32, **SCRYPT)


def session_hash(key: str) -> bytes:
    return hashlib.sha256(key.encode("utf-8")).digest()  # 256 random bits need no slow hash
