//! The checked-in generated modules. This file is hand-written.
#![no_std]
