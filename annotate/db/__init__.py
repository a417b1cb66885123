"""The label database: accounts, logins and the append-only label events (SQLite), and their export."""
