//! Runtime support for jointgen-generated controller modules.
#![no_std]
