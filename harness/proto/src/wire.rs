//! Little-endian packed field encoding shared by every frame layout, and the
//! `frame!` macro that defines a layout once: the Rust struct, its decoder
//! and encoder, and the field table the C header is generated from.

/// A type that can be a field of a frame.
pub trait Wire: Sized + Copy {
    /// Size on the wire, in bytes.
    const SIZE: usize;
    /// C type of one element (`uint16_t`, `float`, …).
    const C_TYPE: &'static str;
    /// Number of elements (1 for a scalar, N for an array).
    const COUNT: usize = 1;
    /// Decodes from exactly `SIZE` bytes.
    fn get(b: &[u8]) -> Self;
    /// Appends `SIZE` bytes.
    fn put(&self, out: &mut Vec<u8>);
}

macro_rules! wire_scalar {
    ($t:ty, $c:literal) => {
        impl Wire for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            const C_TYPE: &'static str = $c;
            fn get(b: &[u8]) -> Self {
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(&b[..Self::SIZE]);
                <$t>::from_le_bytes(a)
            }
            fn put(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}
wire_scalar!(u8, "uint8_t");
wire_scalar!(i8, "int8_t");
wire_scalar!(u16, "uint16_t");
wire_scalar!(i16, "int16_t");
wire_scalar!(u32, "uint32_t");
wire_scalar!(i32, "int32_t");
wire_scalar!(f32, "float");

impl<T: Wire + Default, const N: usize> Wire for [T; N] {
    const SIZE: usize = T::SIZE * N;
    const C_TYPE: &'static str = T::C_TYPE;
    const COUNT: usize = N;
    fn get(b: &[u8]) -> Self {
        let mut a = [T::default(); N];
        for (i, v) in a.iter_mut().enumerate() {
            *v = T::get(&b[i * T::SIZE..]);
        }
        a
    }
    fn put(&self, out: &mut Vec<u8>) {
        for v in self {
            v.put(out);
        }
    }
}

/// One field of a frame layout, as the C header and the checker see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDesc {
    pub name: &'static str,
    pub c_type: &'static str,
    /// 1 for a scalar, N for an array.
    pub count: usize,
    pub offset: usize,
    pub size: usize,
    pub doc: &'static str,
}

/// A frame layout: its type byte, C name and fields.
#[derive(Debug, Clone, Copy)]
pub struct LayoutDesc {
    pub name: &'static str,
    pub c_name: &'static str,
    pub type_byte: u8,
    pub size: usize,
    pub doc: &'static str,
    pub fields: &'static [FieldDesc],
}

/// Defines a frame body layout once. Generates the struct, `SIZE`,
/// `TYPE`, `LAYOUT` (the field table) and `decode`/`encode`.
#[macro_export]
macro_rules! frame {
    (
        $(#[doc = $sdoc:literal])*
        pub struct $name:ident = $ty:literal as $cname:literal {
            $( $(#[doc = $fdoc:literal])* $field:ident : $fty:ty ),* $(,)?
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $fty, )*
        }

        impl $name {
            /// The frame type byte.
            pub const TYPE: u8 = $ty;
            /// Size of the body on the wire.
            pub const SIZE: usize = 0 $( + <$fty as $crate::wire::Wire>::SIZE )*;
            /// The field table (C header generation, checker field names).
            pub const LAYOUT: $crate::wire::LayoutDesc = $crate::wire::LayoutDesc {
                name: stringify!($name),
                c_name: $cname,
                type_byte: $ty,
                size: Self::SIZE,
                doc: concat!($($sdoc),*),
                fields: {
                    const FIELDS: &[$crate::wire::FieldDesc] = &$crate::frame!(@fields 0usize; $( $field : $fty [concat!($($fdoc),*)] ),*);
                    FIELDS
                },
            };

            /// Decodes a body of exactly [`Self::SIZE`] bytes.
            pub fn decode(body: &[u8]) -> Result<Self, $crate::FrameError> {
                if body.len() != Self::SIZE {
                    return Err($crate::FrameError::BadLength {
                        frame: stringify!($name),
                        expected: Self::SIZE,
                        got: body.len(),
                    });
                }
                let mut _at = 0usize;
                $(
                    let $field = <$fty as $crate::wire::Wire>::get(&body[_at..]);
                    _at += <$fty as $crate::wire::Wire>::SIZE;
                )*
                Ok(Self { $($field),* })
            }

            /// Appends the body bytes.
            pub fn encode(&self, out: &mut Vec<u8>) {
                $( $crate::wire::Wire::put(&self.$field, out); )*
            }
        }
    };
    (@fields $off:expr; ) => { [] };
    (@fields $off:expr; $( $field:ident : $fty:ty [$doc:expr] ),+ ) => {
        $crate::frame!(@acc $off; []; $( $field : $fty [$doc] ),+ )
    };
    (@acc $off:expr; [$($done:expr),*]; $field:ident : $fty:ty [$doc:expr] $(, $rf:ident : $rty:ty [$rdoc:expr])* ) => {
        $crate::frame!(@acc $off + <$fty as $crate::wire::Wire>::SIZE;
            [$($done,)* $crate::wire::FieldDesc {
                name: stringify!($field),
                c_type: <$fty as $crate::wire::Wire>::C_TYPE,
                count: <$fty as $crate::wire::Wire>::COUNT,
                offset: $off,
                size: <$fty as $crate::wire::Wire>::SIZE,
                doc: $doc,
            }];
            $( $rf : $rty [$rdoc] ),* )
    };
    (@acc $off:expr; [$($done:expr),*]; ) => { [$($done),*] };
}
