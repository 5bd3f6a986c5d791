//! Linear design of Sections 4 and 5 of the paper with faer.
