/*
 * flash_nvm.c - STM32F4 flash erase/program (RM0090 3.6) and the HAL nvm
 * operations over two banks (see flash_nvm.h).
 */
#include "flash_nvm.h"

#include <errno.h>
#include <stdbool.h>
#include <string.h>

int flash_nvm_init(flash_nvm_t *dev, flash_regs_t *regs, uint8_t *bank0, uint8_t sector0, uint8_t *bank1,
                   uint8_t sector1)
{
    if (dev == NULL || regs == NULL || bank0 == NULL || bank1 == NULL || sector0 > 11u || sector1 > 11u ||
        sector0 == sector1 || ((uintptr_t)bank0 & 3u) != 0u || ((uintptr_t)bank1 & 3u) != 0u) {
        return -EINVAL;
    }
    dev->regs = regs;
    dev->bank_mem[0] = bank0;
    dev->bank_mem[1] = bank1;
    dev->sector[0] = sector0;
    dev->sector[1] = sector1;
    memset(&dev->stats, 0, sizeof(dev->stats));
    return 0;
}

/* Wait for BSY to clear; the first poll comes before the first look so a
 * fake sees the operation the driver just started. */
static int wait_idle(flash_nvm_t *dev)
{
    for (uint32_t i = 0; i < FLASH_NVM_WAIT_POLLS; i++) {
        if (dev->hw_poll != NULL) {
            dev->hw_poll(dev->hw_ctx);
        }
        if ((dev->regs->SR & FLASH_SR_BSY) == 0u) {
            uint32_t sr = dev->regs->SR;
            if ((sr & FLASH_SR_ERRORS) != 0u) {
                dev->regs->SR = sr & (FLASH_SR_ERRORS | FLASH_SR_EOP); /* w1c */
                dev->stats.hw_errors++;
                return -EIO;
            }
            return 0;
        }
    }
    return -ETIMEDOUT;
}

static int unlock(flash_nvm_t *dev)
{
    flash_regs_t *r = dev->regs;
    if ((r->CR & FLASH_CR_LOCK) != 0u) {
        r->KEYR = FLASH_KEY1;
        r->KEYR = FLASH_KEY2;
        if (dev->hw_poll != NULL) {
            dev->hw_poll(dev->hw_ctx);
        }
        if ((r->CR & FLASH_CR_LOCK) != 0u) {
            return -EIO;
        }
    }
    /* Stale flags from an earlier operation would fail this one. */
    uint32_t sr = r->SR & (FLASH_SR_ERRORS | FLASH_SR_EOP);
    if (sr != 0u) {
        r->SR = sr;
    }
    return 0;
}

static void relock(flash_nvm_t *dev)
{
    dev->regs->CR = FLASH_CR_LOCK;
}

/* Before an operation: wait for BSY only; unlock() then clears stale error
 * flags of an earlier operation, which must not fail this one. */
static int wait_not_busy(flash_nvm_t *dev)
{
    for (uint32_t i = 0; i < FLASH_NVM_WAIT_POLLS; i++) {
        if (dev->hw_poll != NULL) {
            dev->hw_poll(dev->hw_ctx);
        }
        if ((dev->regs->SR & FLASH_SR_BSY) == 0u) {
            return 0;
        }
    }
    return -ETIMEDOUT;
}

int flash_erase_sector(flash_nvm_t *dev, uint8_t sector)
{
    if (sector > 11u) {
        return -EINVAL;
    }
    int rc = wait_not_busy(dev);
    if (rc == 0) {
        rc = unlock(dev);
    }
    if (rc != 0) {
        return rc;
    }
    if (dev->before_erase != NULL) {
        dev->before_erase(dev->erase_ctx);
    }
    flash_regs_t *r = dev->regs;
    r->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_SER | ((uint32_t)sector << FLASH_CR_SNB_SHIFT);
    r->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_SER | ((uint32_t)sector << FLASH_CR_SNB_SHIFT) | FLASH_CR_STRT;
    rc = wait_idle(dev);
    dev->stats.erases++;
    relock(dev);
    return rc;
}

int flash_program_word(flash_nvm_t *dev, volatile uint32_t *addr, uint32_t value)
{
    if (((uintptr_t)addr & 3u) != 0u) {
        return -EINVAL;
    }
    int rc = wait_not_busy(dev);
    if (rc == 0) {
        rc = unlock(dev);
    }
    if (rc != 0) {
        return rc;
    }
    dev->regs->CR = FLASH_CR_PSIZE_X32 | FLASH_CR_PG;
    *addr = value;
    rc = wait_idle(dev);
    dev->stats.words_programmed++;
    relock(dev);
    if (rc == 0 && *addr != value) {
        dev->stats.verify_errors++;
        rc = -EIO;
    }
    return rc;
}

uint32_t flash_nvm_size(void *ctx)
{
    (void)ctx;
    return 2u * FLASH_NVM_BANK_BYTES;
}

int flash_nvm_read(void *ctx, uint32_t offset, void *buf, uint32_t len)
{
    flash_nvm_t *dev = ctx;
    if (dev == NULL || (buf == NULL && len > 0u) || offset > 2u * FLASH_NVM_BANK_BYTES ||
        len > 2u * FLASH_NVM_BANK_BYTES - offset) {
        return -EINVAL;
    }
    uint8_t *out = buf;
    while (len > 0u) {
        uint32_t b = offset / FLASH_NVM_BANK_BYTES, in_bank = offset % FLASH_NVM_BANK_BYTES;
        uint32_t n = FLASH_NVM_BANK_BYTES - in_bank;
        if (n > len) {
            n = len;
        }
        memcpy(out, dev->bank_mem[b] + in_bank, n);
        out += n;
        offset += n;
        len -= n;
    }
    return 0;
}

/* Word w of the bank as it should read after writing src at [in_bank,
 * in_bank+n): the new bytes inside the range, base outside (base NULL:
 * blank 0xFF). */
static uint32_t want_word(const uint8_t *base, uint32_t w, uint32_t in_bank, const uint8_t *src, uint32_t n)
{
    uint32_t v = 0;
    for (uint32_t k = 0; k < 4u; k++) {
        uint32_t at = 4u * w + k;
        uint8_t byte;
        if (at >= in_bank && at < in_bank + n) {
            byte = src[at - in_bank];
        } else {
            byte = base != NULL ? base[at] : 0xFFu;
        }
        v |= (uint32_t)byte << (8u * k);
    }
    return v;
}

/* Program every word in [w0, w1) whose wanted value differs from flash. */
static int program_range(flash_nvm_t *dev, uint32_t b, const uint8_t *base, uint32_t w0, uint32_t w1,
                         uint32_t in_bank, const uint8_t *src, uint32_t n)
{
    volatile uint32_t *mem = (volatile uint32_t *)(void *)dev->bank_mem[b];
    for (uint32_t w = w0; w < w1; w++) {
        uint32_t want = want_word(base, w, in_bank, src, n);
        if (mem[w] != want) {
            int rc = flash_program_word(dev, &mem[w], want);
            if (rc != 0) {
                return rc;
            }
        }
    }
    return 0;
}

static int write_in_bank(flash_nvm_t *dev, uint32_t b, uint32_t in_bank, const uint8_t *src, uint32_t n)
{
    const uint8_t *mem = dev->bank_mem[b];
    const uint32_t words = FLASH_NVM_BANK_BYTES / 4u;
    /* In place when every new byte only clears bits of the old one. */
    bool in_place = true;
    for (uint32_t i = 0; i < n; i++) {
        if ((uint8_t)(mem[in_bank + i] & src[i]) != src[i]) {
            in_place = false;
            break;
        }
    }
    int rc;
    if (in_place) {
        rc = program_range(dev, b, mem, in_bank / 4u, (in_bank + n + 3u) / 4u, in_bank, src, n);
    } else {
        bool outside_blank = true;
        for (uint32_t i = 0; i < FLASH_NVM_BANK_BYTES && outside_blank; i++) {
            if ((i < in_bank || i >= in_bank + n) && mem[i] != 0xFFu) {
                outside_blank = false;
            }
        }
        const uint8_t *base = NULL;
        if (!outside_blank) {
            if (dev->rmw_buf == NULL) {
                return -ENOSPC;
            }
            memcpy(dev->rmw_buf, mem, FLASH_NVM_BANK_BYTES);
            base = (const uint8_t *)dev->rmw_buf;
        }
        rc = flash_erase_sector(dev, dev->sector[b]);
        if (rc == 0) {
            rc = program_range(dev, b, base, 0, words, in_bank, src, n);
        }
    }
    if (rc != 0) {
        return rc;
    }
    if (memcmp(mem + in_bank, src, n) != 0) {
        dev->stats.verify_errors++;
        return -EIO;
    }
    return 0;
}

int flash_nvm_write(void *ctx, uint32_t offset, const void *buf, uint32_t len)
{
    flash_nvm_t *dev = ctx;
    if (dev == NULL || (buf == NULL && len > 0u) || offset > 2u * FLASH_NVM_BANK_BYTES ||
        len > 2u * FLASH_NVM_BANK_BYTES - offset) {
        return -EINVAL;
    }
    const uint8_t *src = buf;
    while (len > 0u) {
        uint32_t b = offset / FLASH_NVM_BANK_BYTES, in_bank = offset % FLASH_NVM_BANK_BYTES;
        uint32_t n = FLASH_NVM_BANK_BYTES - in_bank;
        if (n > len) {
            n = len;
        }
        int rc = write_in_bank(dev, b, in_bank, src, n);
        if (rc != 0) {
            return rc;
        }
        src += n;
        offset += n;
        len -= n;
    }
    return 0;
}
