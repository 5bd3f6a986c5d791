//! Descriptions in, validated robots or located errors out.

mod bad;
mod humanoid;
mod load;
mod reduction;
mod unusual;
