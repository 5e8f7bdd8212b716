//! Little-endian field writer and reader over fixed-size buffers.

/// Little-endian writer into a buffer the caller sized (panics past its end:
/// only used with the fixed sizes above).
pub(crate) struct Writer<'a> {
    buf: &'a mut [u8],
    pub(crate) pos: usize,
}

impl<'a> Writer<'a> {
    pub(crate) fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    fn bytes<const K: usize>(&mut self, b: [u8; K]) {
        self.buf[self.pos..self.pos + K].copy_from_slice(&b);
        self.pos += K;
    }

    pub(crate) fn u8(&mut self, v: u8) {
        self.bytes([v]);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.bytes(v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.bytes(v.to_le_bytes());
    }
    pub(crate) fn i32(&mut self, v: i32) {
        self.bytes(v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.bytes(v.to_le_bytes());
    }
    pub(crate) fn f32x3(&mut self, v: [f32; 3]) {
        v.into_iter().for_each(|x| self.f32(x));
    }
}

/// Little-endian reader over a body whose length was checked against its
/// kind (so reads never run past the end).
pub(crate) struct Reader<'a> {
    buf: &'a [u8],
    pub(crate) pos: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    pub(crate) fn skip(&mut self, n: usize) {
        self.pos += n;
    }

    fn bytes<const K: usize>(&mut self) -> [u8; K] {
        let mut b = [0u8; K];
        if let Some(src) = self.buf.get(self.pos..self.pos + K) {
            b.copy_from_slice(src);
        }
        self.pos += K;
        b
    }

    pub(crate) fn u8(&mut self) -> u8 {
        self.bytes::<1>()[0]
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.bytes())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    pub(crate) fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.bytes())
    }
    pub(crate) fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.bytes())
    }
    pub(crate) fn f32x3(&mut self) -> [f32; 3] {
        [self.f32(), self.f32(), self.f32()]
    }
}
