//! End-to-end tests of the command line; filled by its issue.
