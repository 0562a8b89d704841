//! mcap_format (in progress)
